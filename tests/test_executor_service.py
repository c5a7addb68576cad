"""The executor service over real zenoh and a real library: refusals with reasons, the primitive
cache during a library outage, one grasp at a time, a malformed request."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from grasp.reproduce import reference_primitive_payload
from proto import GraspRequest, GraspResult, bus, keys
from services.library.client import LibraryClient
from services.library.testing import LibraryServer

REPO = Path(__file__).resolve().parents[1]


def _start(module: str, router: str, env: dict[str, str], *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", module, *args], cwd=REPO,
                            env=dict(os.environ) | env | {"GC_ROUTER": router, "MUJOCO_GL": "egl"})


def _grasp(session, **fields) -> GraspResult:
    request = GraspRequest(request_id=fields.pop("request_id", "r1"), object_id=fields.pop("object_id", "cylinder_medium"),
                           **fields)
    return bus.request(session, keys.executor_grasp(), request, GraspResult, timeout_s=60)


@pytest.fixture()
def stack(tmp_path):
    from services.library.testing import free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with bus.Router([endpoint]), LibraryServer(tmp_path / "library", router=endpoint) as library:
        client = LibraryClient(library.url, library.token)
        payload = reference_primitive_payload("medium_precision_wrap")
        client.create_primitive({"name": "wrap", "grasp_type": "medium_precision_wrap", "fingers": payload["fingers"],
                                 "volar": payload["volar"], "hand_model": payload["hand_model"]}, "p-wrap")
        client.create_version("wrap", {"payload": payload, "producer": "test"}, "v-wrap")
        env = {"GC_LIBRARY_URL": library.url, "GC_LIBRARY_TOKEN": library.token, "GC_DATA_DIR": str(tmp_path)}
        sim = _start("services.robot_sim", library.router_endpoint, env, "--mode", "realtime", "--cameras", "left_wide")
        executor = _start("services.executor", library.router_endpoint, env)
        session = bus.open_session([library.router_endpoint])
        try:
            bus.wait_alive(session, keys.alive_all(), ["executor", "robot_sim"], timeout_s=60)
            deadline = time.monotonic() + 60  # the token is up before the models are loaded and the queryable declared
            while not list(session.get(keys.executor_grasp(), payload=b"", timeout=2)):
                assert time.monotonic() < deadline, "the executor never answered"
                time.sleep(0.5)
            yield session, library, executor
        finally:
            session.close()
            for process in (executor, sim):
                process.terminate()
                process.wait(20)


def test_refusals_cache_and_one_grasp_at_a_time(stack):
    session, library, executor = stack
    unknown = _grasp(session, object_id="teapot", grasp_type="tripod")
    assert not unknown.success and unknown.phase == "refused" and "unknown object" in unknown.reason
    missing = _grasp(session, grasp_type="tripod")
    assert not missing.success and "no primitive of grasp type 'tripod'" in missing.reason
    absent = _grasp(session, primitive="nothing@latest")
    assert not absent.success and "no primitive nothing@latest" in absent.reason

    # no perception runs here: the grasp starts (the primitive comes from the library), finds no object
    # and aborts safely; while it backs off, a second request is refused as busy
    results: dict[str, GraspResult] = {}
    first = threading.Thread(target=lambda: results.setdefault("a", _grasp(session, request_id="a", primitive="wrap")))
    first.start()
    time.sleep(0.3)
    results["b"] = _grasp(session, request_id="b", primitive="wrap@1")
    first.join(60)
    assert "busy with request 'a'" in results["b"].reason
    assert not results["a"].success and "does not see the object" in results["a"].reason
    assert results["a"].detail["primitive"] == "wrap@1" and not results["a"].detail["primitive_from_cache"]

    library.stop()  # outage: the cached version is used, an uncached one is refused with the reason
    cached = _grasp(session, request_id="c", primitive="wrap@1")
    assert cached.detail.get("primitive_from_cache") is True and "does not see the object" in cached.reason
    outage = _grasp(session, request_id="d", primitive="other@latest")
    assert "unavailable" in outage.reason and "not cached" in outage.reason

    replies = list(session.get(keys.executor_grasp(), payload=b"\x93garbage", timeout=5))
    assert replies and replies[0].err is not None and b"bad GraspRequest" in replies[0].err.payload.to_bytes()
    assert executor.poll() is None  # still running after a malformed request
