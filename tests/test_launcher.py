"""``graspcycle up`` as a user runs it: a real router, real child services, real signals."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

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


def read_until(process: subprocess.Popen, needles: list[str], timeout_s: float) -> str:
    """Read the launcher's output until every needle has appeared (or time runs out)."""
    assert process.stdout is not None
    deadline = time.monotonic() + timeout_s
    lines = []
    while time.monotonic() < deadline and not all(n in "".join(lines) for n in needles):
        lines.append(process.stdout.readline())
    return "".join(lines)


def stop(process: subprocess.Popen) -> str:
    process.send_signal(signal.SIGINT)
    try:
        rest, _ = process.communicate(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
    return rest


def test_up_reports_a_dead_service_with_its_last_lines(tmp_path):
    process, _ = start_up(tmp_path, "--services", "tests.support.ticker", "--no-restart", GC_TICKER_CRASH="0.5")
    output = read_until(process, ["died"], timeout_s=30)
    output += stop(process)
    assert "service tests.support.ticker died (exit status 3)" in output
    assert "crashing on purpose" in output
    assert "restarting" not in output
    assert process.returncode == 1


def test_up_restarts_a_dead_service_with_backoff(tmp_path):
    process, _ = start_up(tmp_path, "--services", "tests.support.ticker", GC_TICKER_CRASH="0.3")
    output = read_until(process, ["(restart 1)", "(restart 2)", "(restart 3)"], timeout_s=40)
    output += stop(process)
    assert "restarting tests.support.ticker in 1.0 s (restart 1)" in output
    assert "restarting tests.support.ticker in 2.0 s (restart 2)" in output
    assert "restarting tests.support.ticker in 4.0 s (restart 3)" in output
    assert output.count("started tests.support.ticker") >= 3


def test_router_with_credentials_admits_only_the_stacks_own_services(tmp_path):
    import zenoh

    credentials = tmp_path / "zenoh-users.txt"
    credentials.write_text("graspcycle:correct-horse\n")
    process, endpoint = start_up(
        tmp_path, "--services", "tests.support.ticker", "--zenoh-credentials", str(credentials)
    )
    observer = None
    try:
        time.sleep(1.0)
        config = bus.session_config("client", connect=[endpoint], credentials=bus.Credentials("graspcycle", "correct-horse"))
        observer = zenoh.open(config)
        assert "ticker" in bus.wait_alive(observer, keys.alive_all(), ["ticker"], timeout_s=30)
        for credentials_tried in (None, bus.Credentials("graspcycle", "wrong")):
            intruder = bus.session_config("client", connect=[endpoint], credentials=credentials_tried)
            intruder.insert_json5("connect/timeout_ms", "1500")
            intruder.insert_json5("connect/exit_on_failure", "true")
            with pytest.raises(zenoh.ZError):
                zenoh.open(intruder)
    finally:
        if observer is not None:
            observer.close()
        stop(process)
