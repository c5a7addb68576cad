"""Typed pub/sub, queries and liveliness through a real in-process zenoh router."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from proto import CameraFrame, JointState, SimReply, SimReset, bus, keys
from proto.clock import SimClock
from proto.messages import Clock
from tests.support.net import free_endpoint


def wait_for(predicate, timeout_s=5.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


@pytest.fixture
def stack():
    endpoint = free_endpoint()
    router = bus.Router([endpoint]).start()
    a, b = bus.open_session([endpoint]), bus.open_session([endpoint])
    yield endpoint, router, a, b
    a.close()
    b.close()
    router.stop()


def joint_state(seq_value: float) -> JointState:
    return JointState(names=["Elbow_R"], position=np.array([seq_value]), velocity=np.zeros(1), effort=np.zeros(1))


def test_typed_messages_arrive_intact(stack):
    _, _, a, b = stack
    got = []
    bus.subscribe(b, "gc/t/**", CameraFrame, lambda m, k: got.append((m, k)))
    time.sleep(0.3)
    image = np.random.default_rng(0).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    sent = CameraFrame(eye="left", kind="wide", image=image, K=np.eye(3), T_base_cam=np.eye(4), stamp_ns=42)
    bus.Publisher(a, "gc/t/cam").put(sent)
    assert wait_for(lambda: got)
    message, key = got[0]
    assert key == "gc/t/cam"
    assert message == sent and message.seq == 0


def test_bad_message_is_dropped_and_counted_while_good_ones_arrive(stack):
    _, _, a, b = stack
    counters = bus.Counters()
    got = []
    bus.subscribe(b, "gc/t/joints", JointState, lambda m, k: got.append(m.position[0]), counters)
    time.sleep(0.3)
    publisher = bus.Publisher(a, "gc/t/joints")
    publisher.put(joint_state(1.0))
    a.put("gc/t/joints", b"\xc1 not msgpack")
    a.put("gc/t/joints", Clock(stamp_ns=1).encode())
    publisher.put(joint_state(2.0))
    assert wait_for(lambda: len(got) == 2)
    assert got == [1.0, 2.0]
    assert wait_for(lambda: counters.dropped == 2)
    assert counters.messages_in == 2


def test_handler_exception_is_counted_not_raised(stack):
    _, _, a, b = stack
    counters = bus.Counters()
    got = []

    def handler(message, _key):
        if message.position[0] < 0:
            raise RuntimeError("boom")
        got.append(message.position[0])

    bus.subscribe(b, "gc/t/joints", JointState, handler, counters)
    time.sleep(0.3)
    publisher = bus.Publisher(a, "gc/t/joints")
    publisher.put(joint_state(-1.0))
    publisher.put(joint_state(3.0))
    assert wait_for(lambda: got == [3.0])
    assert counters.errors == 1


def test_query_reply_and_bad_request(stack):
    _, _, a, b = stack
    bus.serve(a, "gc/t/sim/reset", SimReset, lambda req: SimReply(ok=True, detail={"seed": req.seed}))
    time.sleep(0.3)
    reply = bus.request(b, "gc/t/sim/reset", SimReset(seed=7), SimReply, timeout_s=3)
    assert reply.ok and reply.detail == {"seed": 7}
    replies = list(b.get("gc/t/sim/reset", payload=b"garbage", timeout=3))
    assert replies and replies[0].err is not None
    assert b"bad SimReset request" in replies[0].err.payload.to_bytes()
    with pytest.raises(bus.QueryError, match="no reply"):
        bus.request(b, "gc/t/sim/nobody", SimReset(), SimReply, timeout_s=0.5)


def test_liveliness(stack):
    _, _, a, b = stack
    token = bus.liveliness_token(a, keys.alive("perception"))
    assert "perception" in bus.wait_alive(b, keys.alive_all(), ["perception"], timeout_s=5)
    token.undeclare()
    assert wait_for(lambda: "perception" not in bus.alive(b, keys.alive_all(), timeout_s=0.5))


def test_client_reconnects_after_router_restart():
    endpoint = free_endpoint()
    router = bus.Router([endpoint]).start()
    a, b = bus.open_session([endpoint]), bus.open_session([endpoint])
    try:
        got = []
        bus.subscribe(b, "gc/t/joints", JointState, lambda m, k: got.append(m.position[0]))
        time.sleep(0.3)
        publisher = bus.Publisher(a, "gc/t/joints")
        publisher.put(joint_state(1.0))
        assert wait_for(lambda: got == [1.0])
        router.stop()
        time.sleep(0.5)
        router = bus.Router([endpoint]).start()

        def delivered_again():
            publisher.put(joint_state(2.0))
            return 2.0 in got

        assert wait_for(delivered_again, timeout_s=20)
    finally:
        a.close()
        b.close()
        router.stop()


def test_sim_clock_follows_and_waits(stack):
    _, _, a, b = stack
    clock = SimClock(b, robot="armar3b")
    publisher = bus.Publisher(a, keys.clock("armar3b"))
    time.sleep(0.3)
    assert not clock.started

    def tick():
        for stamp in range(1, 6):
            publisher.put(Clock(stamp_ns=stamp * 10_000_000, mode="lockstep"))
            time.sleep(0.02)

    threading.Thread(target=tick).start()
    assert clock.wait_until(50_000_000, timeout_s=5)
    assert clock.now_ns() == 50_000_000 and clock.mode == "lockstep"
    assert not clock.wait_until(10**12, timeout_s=0.2)
