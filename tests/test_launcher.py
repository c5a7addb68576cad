"""``graspcycle up`` as a user runs it: a real router, real child services, real signals."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from proto import bus, keys
from tests.support.net import free_endpoint

ROOT = Path(__file__).resolve().parents[1]


def start_up(tmp_path: Path, *args: str, **env: str) -> tuple[subprocess.Popen, str]:
    endpoint = free_endpoint()
    command = [sys.executable, "-m", "graspcycle.cli", "up", "--listen", endpoint, "--data-dir", str(tmp_path), *args]
    process = subprocess.Popen(
        command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=dict(os.environ, **env)
    )
    return process, endpoint


def test_up_starts_a_service_shows_it_alive_and_stops_on_sigint(tmp_path):
    process, endpoint = start_up(tmp_path, "--services", "tests.support.ticker,nonexistent_service")
    observer = None
    try:
        time.sleep(1.0)
        observer = bus.open_session([endpoint])
        live = bus.wait_alive(observer, keys.alive_all(), ["ticker"], timeout_s=30)
        assert "ticker" in live
        started = time.monotonic()
        process.send_signal(signal.SIGINT)
        output, _ = process.communicate(timeout=10)
        assert time.monotonic() - started < 5.0
    finally:
        if observer is not None:
            observer.close()
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, output
    assert "service 'nonexistent_service' does not exist yet" in output
    assert "[tests.support.ticker]" in output and "services.ticker: started" in output
    assert "[graspcycle] stopped" in output


def test_up_reports_a_dead_service_with_its_last_lines(tmp_path):
    process, _ = start_up(tmp_path, "--services", "tests.support.ticker", GC_TICKER_CRASH="1")
    try:
        deadline = time.monotonic() + 30
        lines = []
        assert process.stdout is not None
        while time.monotonic() < deadline:
            line = process.stdout.readline()
            lines.append(line)
            if "died" in line:
                break
        process.send_signal(signal.SIGINT)
        rest, _ = process.communicate(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
    output = "".join(lines) + rest
    assert "service tests.support.ticker died (exit status 3)" in output
    assert "crashing on purpose" in output
    assert process.returncode == 1
