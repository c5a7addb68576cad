"""``python -m services.library`` as a process: a clean shutdown however many signals arrive."""

from __future__ import annotations

import signal
import threading
from pathlib import Path

import httpx

from services.library.testing import LibraryServer

PRIMITIVE = {"name": "shutdown", "grasp_type": "tripod", "fingers": [0, 1, 2], "volar": False, "hand_model": "h"}


def test_two_sigints_under_load_stop_the_server_cleanly(tmp_path: Path) -> None:
    log = tmp_path / "library.log"
    server = LibraryServer(tmp_path / "data", log_path=log)
    server.start()
    try:
        stop = threading.Event()
        with httpx.Client(base_url=server.url, headers=server.headers, timeout=5) as client:
            client.post("/v1/primitives", json=PRIMITIVE).raise_for_status()

            def poll() -> None:  # a learner-like client on a keep-alive connection
                while not stop.is_set():
                    try:
                        client.get("/v1/events")
                    except httpx.HTTPError:
                        return

            poller = threading.Thread(target=poll)
            poller.start()
            server.process.send_signal(signal.SIGINT)  # Ctrl-C from the terminal …
            server.process.send_signal(signal.SIGINT)  # … and forwarded by `graspcycle up`
            code = server.process.wait(30)
            stop.set()
            poller.join(10)
    finally:
        server.stop()
    text = log.read_text()
    assert code == 0, text
    assert "received SIGINT, stopping" in text and "services.library: stopped" in text, text
    assert "Traceback" not in text and "CancelledError" not in text, text
