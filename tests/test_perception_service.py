"""``python -m services.perception`` against ``python -m services.robot_sim`` in lockstep on a real router.

The simulator waits for perception's StepAck after every camera set, so the figures do not depend
on the machine's speed. A demonstration runs; perception publishes its tracks in the base frame,
acknowledges every set and moves the head; the tracks are compared with the simulator's ground
truth (only this test reads ``gt/``; perception itself never subscribes to it).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from proto import SimDemonstrate, SimReply, SimReset, bus, decode_any, keys
from tests.support.net import free_endpoint

ROOT = Path(__file__).resolve().parents[1]
PERCEPTION = ROOT / "services" / "perception"


def test_perception_never_subscribes_to_ground_truth():
    for path in PERCEPTION.rglob("*.py"):
        text = path.read_text()
        assert "keys.gt(" not in text and not re.search(r"[\"']gc/[^\"']*/gt/", text), f"{path} touches gt/"
        assert "image_points" not in text and "gt_demonstrator" not in text, f"{path} reads simulator truth"


class Stack:
    """Router, robot_sim (lockstep on perception) and perception processes, and a recording session."""

    def __init__(self):
        self.endpoint = free_endpoint()
        self.router = bus.Router([self.endpoint]).start()
        env = dict(os.environ, MUJOCO_GL="egl", PYTHONUNBUFFERED="1")
        common = ["--router", self.endpoint, "--log-level", "WARNING"]
        self.perception = subprocess.Popen([sys.executable, "-m", "services.perception", *common], cwd=ROOT, env=env,
                                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.sim = subprocess.Popen([sys.executable, "-m", "services.robot_sim", *common, "--mode", "lockstep",
                                     "--lockstep-participants", "perception", "--lockstep-timeout", "5"],
                                    cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.session = bus.open_session([self.endpoint])
        self.samples: dict[str, list] = defaultdict(list)
        self.lock = threading.Lock()
        self.subscriber = self.session.declare_subscriber("gc/armar3b/**", self._record)

    def _record(self, sample) -> None:
        key = str(sample.key_expr)
        if "/camera/" in key:
            return
        try:
            message = decode_any(sample.payload.to_bytes())
        except Exception:
            return
        with self.lock:
            self.samples[key].append(message)

    def messages(self, key: str) -> list:
        with self.lock:
            return list(self.samples[key])

    def query(self, name: str, request, timeout_s: float = 10.0) -> SimReply:
        return bus.request(self.session, keys.sim(name), request, SimReply, timeout_s=timeout_s)

    def wait_ready(self, timeout_s: float = 90.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for p in (self.sim, self.perception):
                assert p.poll() is None, p.stdout.read()
            try:
                self.query("state", SimReset(), timeout_s=1.0)
                if "perception" in bus.alive(self.session, keys.alive_all(), timeout_s=1.0):
                    return
            except bus.QueryError:
                pass
            time.sleep(0.2)
        raise TimeoutError("the stack did not come up")

    def close(self) -> list[str]:
        outputs = []
        for p in (self.sim, self.perception):
            p.terminate()
            try:
                out, _ = p.communicate(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                out, _ = p.communicate()
            outputs.append(out)
        self.session.close()
        self.router.stop()
        return outputs


@pytest.fixture(scope="module")
def stack():
    s = Stack()
    try:
        s.wait_ready()
        yield s
    finally:
        outputs = s.close()
        assert s.perception.returncode == 0, outputs[1][-3000:]


@pytest.fixture(scope="module")
def demonstration(stack):
    """Run one demonstration through the stack; the records of its camera sets."""
    reply = stack.query("demonstrate", SimDemonstrate(grasp_type="tripod", object_id="cylinder_medium", seed=1))
    assert reply.ok, reply.error
    start_ns = int(reply.detail["start_ns"])
    end_ns = start_ns + int(1e9 * reply.detail["duration_s"])
    tips_key = keys.perception("fingertips")
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        tracks = stack.messages(tips_key)
        if tracks and tracks[-1].stamp_ns >= end_ns:
            break
        assert stack.perception.poll() is None, "perception died"
        time.sleep(0.2)
    within = lambda messages: [m for m in messages if start_ns <= m.stamp_ns <= end_ns]  # noqa: E731
    return {
        "tracks": within(stack.messages(tips_key)),
        "hands": within(stack.messages(keys.perception("hand"))),
        "acks": stack.messages(keys.step_ack("perception")),
        "commands": [c for c in stack.messages(keys.joints_command()) if c.source == "perception"],
        "truth": {m.stamp_ns: m for m in stack.messages(keys.gt("demonstrator"))},
        "left": {m.stamp_ns: m for m in stack.messages(keys.gt("image/left/foveal"))},
        "right": {m.stamp_ns: m for m in stack.messages(keys.gt("image/right/foveal"))},
    }


def test_lockstep_every_set_is_processed_acknowledged_and_the_head_follows(demonstration):
    d = demonstration
    assert len(d["tracks"]) >= 100, "one FingertipTrack per camera set of the demonstration"
    assert {t.stamp_ns for t in d["tracks"]} <= {a.stamp_ns for a in d["acks"]}, "every processed set is acknowledged"
    assert all(t.frame == "base" for t in d["tracks"])
    assert d["commands"] and set(d["commands"][-1].names) == {"Neck_1_Pitch", "Neck_3_Yaw", "Cameras", "Eye_Left", "Eye_Right"}


def test_lockstep_hand_is_tracked_in_3d(demonstration):
    d = demonstration
    errors = [np.linalg.norm(h.position - d["truth"][h.stamp_ns].hand_pose[:3, 3]) for h in d["hands"]
              if not h.lost and h.stamp_ns in d["truth"]]
    # the median is 20–32 mm from run to run (lockstep timing under load), on main as here: the wide
    # views' depth, 1 px of disparity is 9–30 mm at the demonstrator's distance; a lost track is metres off
    assert len(errors) > 0.8 * len(d["hands"]) and np.median(errors) < 0.04


@pytest.mark.xfail(strict=True, reason="fingertips are tracked to ~4 mm on the open hand, but not yet through the "
                                       "closing and enclosing of a grasp (see bench/results/perception.json)")
def test_lockstep_fingertips_within_10_mm(demonstration):
    d = demonstration
    errors = []
    for t in d["tracks"]:
        if t.stamp_ns not in d["truth"] or t.stamp_ns not in d["left"] or t.stamp_ns not in d["right"]:
            continue
        seen = d["left"][t.stamp_ns].fingertips_visible & d["right"][t.stamp_ns].fingertips_visible
        ok = seen & ~t.lost & (t.confidence > 0.5)
        errors.extend(np.linalg.norm(t.position[ok] - d["truth"][t.stamp_ns].fingertips[ok], axis=1))
    assert len(errors) >= 20
    assert np.max(errors) < 0.010
