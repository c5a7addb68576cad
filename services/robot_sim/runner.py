"""The simulation loop and its three clock modes (DESIGN §4 Time), without zenoh.

Each control tick (100 Hz by default) the loop steps the :class:`Simulator` and hands every
message to ``publish(channel, message)``, where a channel is a tuple naming the proto key:
``("clock",)``, ``("joints",)``, ``("ft", side)``, ``("tactile", side)``, ``("imu",)``,
``("camera", eye, kind)`` and, with ground truth on, ``("gt", "demonstrator")``,
``("gt", "objects")``, ``("gt", "hand", side)``, ``("gt", "image", eye, kind)``.

Modes: ``fast`` steps as fast as it can; ``realtime`` sleeps so simulation time keeps pace with
the wall clock (falling behind by more than :data:`MAX_LAG_S` re-anchors instead of racing to
catch up); ``lockstep`` announces a camera tick's stamp to its :class:`LockstepBarrier` before it
publishes any message of that tick (sensors, then the camera set), then waits until every
participant acknowledged that stamp, or the barrier's timeout; with per-tick participants (the
executor) it does the same on every control tick, waiting for those only between camera sets.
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

    def _messages(self) -> tuple[list[tuple[tuple, Message]], list[tuple[tuple, Message]]]:
        """Step once and read everything out under the simulator's lock (so a query such as a
        reset cannot fall between the step and the readings): sensor and camera messages."""
        sim = self.sim
        with sim.lock:
            sim.step()
            self._measure()
            stamp = sim.stamp_ns
            sensors: list[tuple[tuple, Message]] = [
                (("clock",), Clock(stamp_ns=stamp, frame="", mode=self.mode, rtf=float(self.rtf))),
                (("joints",), sim.joint_state()),
                *((("ft", w.side), w) for w in sim.wrenches()),
                *((("tactile", t.side), t) for t in sim.tactile()),
                (("imu",), sim.imu()),
            ]
            if self.ground_truth:
                sensors += [(("gt", "demonstrator"), sim.gt_demonstrator()), (("gt", "objects"), sim.gt_objects())]
                sensors += [(("gt", "hand", h.side), h) for h in sim.gt_robot_hands()]
            cameras: list[tuple[tuple, Message]] = []
            if sim.camera_due():
                cameras = [(("camera", f.eye, f.kind), f) for f in sim.camera_set()]
                if self.ground_truth:
                    cameras += [(("gt", "image", p.eye, p.kind), p) for p in sim.image_points()]
            return sensors, cameras

    def tick(self) -> None:
        """One control period: step, publish sensors (and cameras when due), pace or wait."""
        sensors, cameras = self._messages()
        lockstep = self.mode == "lockstep" and (bool(cameras) or self.barrier.waits_every_tick)
        if lockstep:
            # before anything of this tick goes out: a participant acking on the joint state (the
            # executor) or on the camera set then acks the stamp awaited, never the previous tick's
            self.barrier.expect(sensors[0][1].stamp_ns, camera_set=bool(cameras))
        for channel, message in sensors + cameras:
            self.publish(channel, message)
        if lockstep:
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
