"""``python -m services.robot_sim`` as a process on a real zenoh router: it publishes every robot_sim
key, answers the sim queries, survives bad input, and in lockstep waits for StepAcks."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from proto import (
    CameraFrame,
    Clock,
    JointCommand,
    SimDemonstrate,
    SimInjectErrors,
    SimReply,
    SimReset,
    SimSpawn,
    StepAck,
    bus,
    decode_any,
    keys,
)

ROOT = Path(__file__).resolve().parents[1]


def _endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


class Running:
    """A router, a robot_sim process and a client session that records every sample it sees."""

    def __init__(self, *flags: str):
        self.endpoint = _endpoint()
        self.router = bus.Router([self.endpoint]).start()
        env = dict(os.environ, MUJOCO_GL="egl", PYTHONUNBUFFERED="1")
        self.process = subprocess.Popen(
            [sys.executable, "-m", "services.robot_sim", "--router", self.endpoint, "--log-level", "WARNING", *flags],
            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )
        self.session = bus.open_session([self.endpoint])
        self.samples: dict[str, list] = defaultdict(list)
        self._lock = threading.Lock()
        self._subscriber = self.session.declare_subscriber("gc/armar3b/**", self._record)
        self.wait_ready()

    def _record(self, sample) -> None:
        with self._lock:
            self.samples[str(sample.key_expr)].append(sample.payload.to_bytes())

    def wait_ready(self, timeout_s: float = 60.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            assert self.process.poll() is None, self.process.stdout.read()
            try:
                self.query("state", SimReset(), timeout_s=1.0)
                return
            except bus.QueryError:
                time.sleep(0.2)
        raise TimeoutError("robot_sim did not answer")

    def query(self, name: str, request, timeout_s: float = 10.0) -> SimReply:
        return bus.request(self.session, keys.sim(name), request, SimReply, timeout_s=timeout_s)

    def latest(self, key: str):
        with self._lock:
            return decode_any(self.samples[key][-1]) if self.samples[key] else None

    def count(self, key: str) -> int:
        with self._lock:
            return len(self.samples[key])

    def wait_for(self, predicate, timeout_s: float = 20.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not predicate():
            assert time.monotonic() < deadline, "condition not reached in time"
            assert self.process.poll() is None, "robot_sim died"
            time.sleep(0.02)

    def close(self) -> str:
        self.process.terminate()
        try:
            output, _ = self.process.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            self.process.kill()
            output, _ = self.process.communicate()
        self.session.close()
        self.router.stop()
        return output


@pytest.fixture(scope="module")
def sim_process():
    running = Running("--mode", "realtime")
    yield running
    output = running.close()
    assert running.process.returncode == 0, output


def test_publishes_every_key_with_sim_time(sim_process):
    expected = [keys.clock(), keys.joints_state(), keys.imu(), *(keys.ft(s) for s in ("left", "right")),
                *(keys.tactile(s) for s in ("left", "right")),
                *(keys.camera(e, k) for e in ("left", "right") for k in ("wide", "foveal")),
                keys.gt("demonstrator"), keys.gt("objects"), keys.gt("hand/right"), keys.gt("image/left/foveal")]
    sim_process.wait_for(lambda: all(sim_process.count(k) >= 2 for k in expected))
    clock = sim_process.latest(keys.clock())
    assert isinstance(clock, Clock) and clock.mode == "realtime" and clock.stamp_ns > 0
    frames = [sim_process.latest(keys.camera(e, k)) for e in ("left", "right") for k in ("wide", "foveal")]
    assert all(isinstance(f, CameraFrame) and f.image.shape == (480, 640, 3) for f in frames)
    assert all(f.stamp_ns % 40_000_000 == 0 for f in frames)  # 25 Hz exposures on the 100 Hz grid


def test_queries_answer_and_refuse_clearly(sim_process):
    state = sim_process.query("state", SimReset())
    assert state.ok and "cylinder_medium" in state.detail["in_scene"]
    pose = np.eye(4)
    pose[:3, 3] = (0.05, 0.62, 0.97)
    spawned = sim_process.query("spawn", SimSpawn(object_ids=["sphere_medium"], poses=pose[None], replace=False))
    assert spawned.ok and "sphere_medium" in spawned.detail["in_scene"]
    bad = sim_process.query("spawn", SimSpawn(object_ids=["no_such_object"], poses=pose[None]))
    assert not bad.ok and "unknown object" in bad.error
    refused = sim_process.query("demonstrate", SimDemonstrate(grasp_type="not_a_grasp", object_id="sphere_medium"))
    assert not refused.ok and "not annotated" in refused.error
    levels = SimInjectErrors(encoder_offset_std_rad=0.01, image_noise_std=2.0, seed=4)
    injected = sim_process.query("inject_errors", levels)
    assert injected.ok and injected.detail["encoder_offset_std_rad"] == 0.01
    too_big = sim_process.query("inject_errors", SimInjectErrors(camera_rotation_rad=3.0))
    assert not too_big.ok and "camera extrinsic" in too_big.error
    reset = sim_process.query("reset", SimReset())
    assert reset.ok
    after = sim_process.query("state", SimReset())
    assert "sphere_medium" not in after.detail["in_scene"] and after.detail["errors"]["encoder_offset_std_rad"] == 0.0


def test_bad_commands_and_payloads_do_not_crash_it(sim_process):
    session = sim_process.session
    command = bus.Publisher(session, keys.joints_command())
    command.put(JointCommand(source="test", names=["Elbow_R", "Not_A_Joint"], position=np.array([9.0, 0.0])))
    for junk in (b"", b"\x00\xff garbage", b"\x81\xa4type\xacJointCommand"):
        session.put(keys.joints_command(), junk)
        session.put(keys.step_acks().replace("*", "perception"), junk)
    with pytest.raises(bus.QueryError):
        bus.request(session, keys.sim("spawn"), StepAck(service="x"), SimReply)  # wrong request type
    replies = session.get(keys.sim("demonstrate"), payload=b"\x93\x01\x02\x03", timeout=5.0)
    assert [r.err is not None for r in replies] == [True]
    before = sim_process.latest(keys.clock()).stamp_ns
    sim_process.wait_for(lambda: sim_process.latest(keys.clock()).stamp_ns > before + 100_000_000)
    state = sim_process.query("state", SimReset())
    assert state.detail["commands"]["clamped"] >= 1 and state.detail["commands"]["unknown"] >= 1
    assert sim_process.process.poll() is None


def test_lockstep_waits_for_acks_and_times_out():
    running = Running("--mode", "lockstep", "--lockstep-participants", "tester", "--lockstep-timeout", "0.6",
                      "--lockstep-startup-wait", "0", "--cameras", "left_wide")
    try:
        camera = keys.camera("left", "wide")
        running.wait_for(lambda: running.count(camera) >= 1)
        # Without an ack the simulator holds its clock at the camera set for the timeout.
        first = running.latest(camera).stamp_ns
        time.sleep(0.3)
        assert running.latest(keys.clock()).stamp_ns == first
        running.wait_for(lambda: running.latest(camera).stamp_ns > first, timeout_s=5)
        # With acks it goes on at once.
        ack = bus.Publisher(running.session, keys.step_ack("tester"))
        acked = []
        for _ in range(5):
            frame = running.latest(camera)
            started = time.monotonic()
            ack.put(StepAck(stamp_ns=frame.stamp_ns, service="tester"))
            running.wait_for(lambda: running.latest(camera).stamp_ns > frame.stamp_ns, timeout_s=5)
            acked.append(time.monotonic() - started)
        assert np.median(acked) < 0.4
        state = running.query("state", SimReset())
        assert state.detail["lockstep"]["timeouts"] >= 1
        assert state.detail["lockstep"]["participants"] == ["tester"]
    finally:
        running.close()


def test_a_bad_configuration_exits_with_a_clear_message():
    endpoint = _endpoint()
    with bus.Router([endpoint]):
        result = subprocess.run(
            [sys.executable, "-m", "services.robot_sim", "--router", endpoint, "--physics-hz", "300"],
            cwd=ROOT, env=dict(os.environ, MUJOCO_GL="egl"), capture_output=True, text=True, timeout=60,
        )
    assert result.returncode != 0
    assert "bad configuration: physics_hz must be ≥ 500" in result.stderr
