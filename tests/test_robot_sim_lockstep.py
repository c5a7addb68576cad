"""Lockstep (DESIGN §4 Time): the barrier waits for every participant's StepAck of a camera set and
times out correctly; the simulation loop blocks on it after each camera set."""

from __future__ import annotations

import threading
import time

import services.robot_sim  # noqa: F401

import pytest

from services.robot_sim.lockstep import LockstepBarrier
from services.robot_sim.runner import SimLoop
from services.robot_sim.simulator import SimConfig, Simulator


def _ack_later(barrier: LockstepBarrier, service: str, stamp: int, delay_s: float) -> threading.Thread:
    thread = threading.Thread(target=lambda: (time.sleep(delay_s), barrier.ack(service, stamp)))
    thread.start()
    return thread


def test_wait_returns_when_every_participant_acked():
    barrier = LockstepBarrier(["perception", "executor"], timeout_s=2.0)
    barrier.expect(40_000_000)
    threads = [_ack_later(barrier, "perception", 40_000_000, 0.05), _ack_later(barrier, "executor", 40_000_000, 0.15)]
    start = time.monotonic()
    assert barrier.wait()
    elapsed = time.monotonic() - start
    assert 0.12 <= elapsed < 1.0
    assert barrier.timeouts == 0
    for thread in threads:
        thread.join()


def test_wait_times_out_counts_and_logs_once(caplog):
    barrier = LockstepBarrier(["perception", "executor"], timeout_s=0.2)
    for stamp in (40_000_000, 80_000_000):
        barrier.expect(stamp)
        barrier.ack("perception", stamp)
        start = time.monotonic()
        assert not barrier.wait()
        assert 0.18 <= time.monotonic() - start < 0.6
    assert barrier.timeouts == 2
    assert barrier.last_missing == {"executor"}
    assert sum("no StepAck" in r.getMessage() for r in caplog.records) == 1


def test_stale_and_foreign_acks_do_not_count():
    barrier = LockstepBarrier(["perception"], timeout_s=0.1)
    barrier.expect(80_000_000)
    assert not barrier.ack("perception", 40_000_000)  # an old set
    assert not barrier.ack("intruder", 80_000_000)  # not a participant
    assert not barrier.wait()
    assert barrier.stale_acks == 2
    barrier.expect(120_000_000)
    assert barrier.ack("perception", 120_000_000)
    assert barrier.wait()


def test_no_participants_never_waits():
    barrier = LockstepBarrier([], timeout_s=5.0)
    barrier.expect(1)
    start = time.monotonic()
    assert barrier.wait()
    assert time.monotonic() - start < 0.1


def test_bad_timeout_is_refused():
    with pytest.raises(ValueError):
        LockstepBarrier(["perception"], timeout_s=0)


def test_loop_blocks_after_each_camera_set_until_acked():
    """The loop runs in this thread (it owns the GL context); a participant thread watches and acks."""
    sim = Simulator(SimConfig(cameras=("left_wide",)))
    barrier = LockstepBarrier(["perception"], timeout_s=5.0)
    published: list[tuple] = []
    camera_stamps: list[int] = []
    ticks_while_waiting: list[int] = []

    def publish(channel, message):
        published.append(channel)
        if channel[0] == "camera":
            camera_stamps.append(message.stamp_ns)

    def participant():
        for n, stamp in enumerate((40_000_000, 80_000_000), start=1):
            deadline = time.monotonic() + 10
            while len(camera_stamps) < n and time.monotonic() < deadline:
                time.sleep(0.005)
            time.sleep(0.3)  # the simulator must not move on meanwhile
            ticks_while_waiting.append((sim.tick, len(camera_stamps)))
            barrier.ack("perception", stamp)

    helper = threading.Thread(target=participant)
    helper.start()
    loop = SimLoop(sim, publish, "lockstep", barrier)
    start = time.monotonic()
    assert loop.run(threading.Event(), 10) == 10
    helper.join(timeout=10)
    assert time.monotonic() - start >= 0.6
    assert ticks_while_waiting == [(4, 1), (8, 2)]
    assert camera_stamps == [40_000_000, 80_000_000]
    assert barrier.timeouts == 0
    assert ("clock",) in published and ("gt", "image", "left", "wide") in published
    sim.close()


def test_an_ack_on_the_joint_state_of_a_camera_tick_is_for_the_awaited_set():
    """The executor acks when it has the joint state of the camera tick (published before the
    images): that ack must count for the set being published, so the loop never waits for it."""
    sim = Simulator(SimConfig(cameras=("left_wide",)))
    barrier = LockstepBarrier(["executor"], timeout_s=0.3)

    def publish(channel, message):
        if channel == ("joints",) and message.stamp_ns % 40_000_000 == 0:
            assert barrier.ack("executor", message.stamp_ns)

    loop = SimLoop(sim, publish, "lockstep", barrier, ground_truth=False)
    assert loop.run(threading.Event(), 12) == 12
    assert barrier.timeouts == 0 and barrier.stale_acks == 0
    sim.close()


def test_a_tick_participant_is_waited_for_on_every_tick_and_perception_on_camera_sets_only():
    """The executor (per-tick participant) acks each joint state late; the loop must not step on
    before it did, so every tick's command reaches the simulator before the next step."""
    sim = Simulator(SimConfig(cameras=("left_wide",)))
    barrier = LockstepBarrier(["perception"], timeout_s=5.0, tick_participants=["executor"])
    acked: list[int] = []
    stepped_before_ack: list[int] = []

    def publish(channel, message):
        if channel == ("joints",):
            stamp = message.stamp_ns
            if stamp > 10_000_000 and (not acked or acked[-1] != stamp - 10_000_000):
                stepped_before_ack.append(stamp)  # stepped on before the previous tick's ack

            def executor():
                time.sleep(0.02)
                acked.append(stamp)
                assert barrier.ack("executor", stamp)
            threading.Thread(target=executor).start()
        if channel[0] == "camera":
            assert barrier.ack("perception", message.stamp_ns)

    loop = SimLoop(sim, publish, "lockstep", barrier, ground_truth=False)
    start = time.monotonic()
    assert loop.run(threading.Event(), 10) == 10
    assert time.monotonic() - start >= 10 * 0.02
    assert acked == [10_000_000 * k for k in range(1, 11)]
    assert not stepped_before_ack and barrier.timeouts == 0 and barrier.stale_acks == 0
    sim.close()


def test_a_tick_participant_that_missed_a_wait_is_not_waited_for_until_it_acks_again():
    barrier = LockstepBarrier([], timeout_s=0.1, tick_participants=["executor"])
    barrier.expect(10_000_000, camera_set=False)
    assert not barrier.wait() and barrier.last_missing == {"executor"}
    start = time.monotonic()
    for stamp in (20_000_000, 30_000_000):  # a dead executor costs one timeout, not one per tick
        barrier.expect(stamp, camera_set=False)
        assert barrier.wait()
    assert time.monotonic() - start < 0.05
    assert not barrier.ack("executor", 10_000_000)  # a late ack: alive again
    barrier.expect(40_000_000, camera_set=False)
    _ack_later(barrier, "executor", 40_000_000, 0.05).join()
    assert barrier.wait() and barrier.timeouts == 1


def test_fast_mode_runs_without_waiting():
    sim = Simulator(SimConfig(cameras=("left_wide",)))
    loop = SimLoop(sim, lambda channel, message: None, "fast", ground_truth=False)
    assert loop.run(threading.Event(), 8) == 8
    assert sim.stamp_ns == 80_000_000
    assert loop.rtf > 0
    sim.close()
