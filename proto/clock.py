"""The simulation clock as seen by a service (DESIGN §4 Time).

Simulation time is the only clock: robot_sim publishes :class:`proto.Clock` and every
other service reads time from it, never from the wall clock.
"""

from __future__ import annotations

import threading

import zenoh

from proto import keys
from proto.bus import Counters, subscribe
from proto.messages import Clock


class SimClock:
    """Follows ``gc/{robot}/clock``; ``now_ns()`` is the latest simulation time seen."""

    def __init__(self, session: zenoh.Session, robot: str = keys.DEFAULT_ROBOT, counters: Counters | None = None):
        self._cond = threading.Condition()
        self._stamp_ns = -1
        self.mode = ""
        self._subscriber = subscribe(session, keys.clock(robot), Clock, self._on_clock, counters)

    def _on_clock(self, message: Clock, _key: str) -> None:
        with self._cond:
            if message.stamp_ns >= self._stamp_ns or message.stamp_ns == 0:
                self._stamp_ns = message.stamp_ns
                self.mode = message.mode
                self._cond.notify_all()

    @property
    def started(self) -> bool:
        """True once a clock message has arrived."""
        return self._stamp_ns >= 0

    def now_ns(self) -> int:
        """Latest simulation time in nanoseconds (−1 before the first clock message)."""
        return self._stamp_ns

    def now_s(self) -> float:
        return max(self._stamp_ns, 0) * 1e-9

    def wait_until(self, stamp_ns: int, timeout_s: float) -> bool:
        """Block until simulation time reaches ``stamp_ns``; False on a wall-clock timeout."""
        with self._cond:
            return self._cond.wait_for(lambda: self._stamp_ns >= stamp_ns, timeout=timeout_s)

    def close(self) -> None:
        self._subscriber.undeclare()
