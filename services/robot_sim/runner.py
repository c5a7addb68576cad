"""The simulation loop and its three clock modes (DESIGN §4 Time), without zenoh.

Each control tick (100 Hz by default) the loop steps the :class:`Simulator` and hands every
message to ``publish(channel, message)``, where a channel is a tuple naming the proto key:
``("clock",)``, ``("joints",)``, ``("ft", side)``, ``("tactile", side)``, ``("imu",)``,
``("camera", eye, kind)`` and, with ground truth on, ``("gt", "demonstrator")``,
``("gt", "objects")``, ``("gt", "hand", side)``, ``("gt", "image", eye, kind)``.

Modes: ``fast`` steps as fast as it can; ``realtime`` sleeps so simulation time keeps pace with
the wall clock (falling behind by more than :data:`MAX_LAG_S` re-anchors instead of racing to
catch up); ``lockstep`` publishes each camera set and then waits on a :class:`LockstepBarrier`
until every participant acknowledged its stamp, or the barrier's timeout.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable

from proto import Clock, Message
from proto.messages import CLOCK_MODES
from services.robot_sim.lockstep import LockstepBarrier
from services.robot_sim.simulator import Simulator

MAX_LAG_S = 0.5
RTF_WINDOW_TICKS = 100

Publish = Callable[[tuple, Message], None]


class SimLoop:
    def __init__(
        self,
        sim: Simulator,
        publish: Publish,
        mode: str = "realtime",
        barrier: LockstepBarrier | None = None,
        ground_truth: bool = True,
    ):
        if mode not in CLOCK_MODES:
            raise ValueError(f"mode must be one of {list(CLOCK_MODES)}, got {mode!r}")
        if mode == "lockstep" and barrier is None:
            raise ValueError("lockstep mode needs a LockstepBarrier")
        self.sim = sim
        self.publish = publish
        self.mode = mode
        self.barrier = barrier
        self.ground_truth = ground_truth
        self._wall = deque(maxlen=RTF_WINDOW_TICKS)
        self._anchor: tuple[float, float] | None = None
        self.rtf = 0.0

    def _measure(self) -> None:
        now = time.perf_counter()
        self._wall.append((now, self.sim.time_s))
        if len(self._wall) > 1:
            (w0, s0), (w1, s1) = self._wall[0], self._wall[-1]
            self.rtf = (s1 - s0) / (w1 - w0) if w1 > w0 else 0.0

    def _pace(self) -> None:
        now = time.perf_counter()
        if self._anchor is None:
            self._anchor = (now, self.sim.time_s)
        wall0, sim0 = self._anchor
        ahead = (self.sim.time_s - sim0) - (now - wall0)
        if ahead > 0:
            time.sleep(ahead)
        elif ahead < -MAX_LAG_S:
            self._anchor = (now, self.sim.time_s)

    def tick(self) -> None:
        """One control period: step, publish sensors (and cameras when due), pace or wait."""
        sim = self.sim
        sim.step()
        self._measure()
        stamp = sim.stamp_ns
        self.publish(("clock",), Clock(stamp_ns=stamp, frame="", mode=self.mode, rtf=float(self.rtf)))
        self.publish(("joints",), sim.joint_state())
        for wrench in sim.wrenches():
            self.publish(("ft", wrench.side), wrench)
        for tactile in sim.tactile():
            self.publish(("tactile", tactile.side), tactile)
        self.publish(("imu",), sim.imu())
        if self.ground_truth:
            self.publish(("gt", "demonstrator"), sim.gt_demonstrator())
            self.publish(("gt", "objects"), sim.gt_objects())
            for hand in sim.gt_robot_hands():
                self.publish(("gt", "hand", hand.side), hand)
        if sim.camera_due():
            frames = sim.camera_set()
            if self.mode == "lockstep":
                self.barrier.expect(stamp)
            for frame in frames:
                self.publish(("camera", frame.eye, frame.kind), frame)
            if self.ground_truth:
                for points in sim.image_points():
                    self.publish(("gt", "image", points.eye, points.kind), points)
            if self.mode == "lockstep":
                self.barrier.wait()
        if self.mode == "realtime":
            self._pace()

    def run(self, stop: threading.Event, max_ticks: int | None = None) -> int:
        """Tick until ``stop`` is set (or ``max_ticks`` ticks); return the number of ticks run."""
        ticks = 0
        while not stop.is_set() and (max_ticks is None or ticks < max_ticks):
            self.tick()
            ticks += 1
        return ticks
