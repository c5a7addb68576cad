"""The lockstep barrier of DESIGN §4 Time: after each camera set, wait for every participant's StepAck.

robot_sim calls :meth:`LockstepBarrier.expect` with the camera set's stamp *before* publishing
anything of that tick (the joint state and the other sensors go out first, and a participant may
ack on them), publishes, then :meth:`LockstepBarrier.wait`. Participants acknowledge with a StepAck carrying that
stamp (acks for other stamps are ignored). A wait that runs out of wall time is counted and logged
once per participant set; the simulation then goes on.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Iterable

log = logging.getLogger("services.robot_sim.lockstep")


class LockstepBarrier:
    def __init__(self, participants: Iterable[str], timeout_s: float = 2.0):
        self.participants = frozenset(p for p in participants if p)
        if timeout_s <= 0:
            raise ValueError(f"lockstep timeout must be positive, got {timeout_s}")
        self.timeout_s = float(timeout_s)
        self.timeouts = 0
        self.stale_acks = 0
        self.last_missing: frozenset[str] = frozenset()
        self._cond = threading.Condition()
        self._stamp_ns = -1
        self._acked: set[str] = set()
        self._logged: set[frozenset[str]] = set()

    def expect(self, stamp_ns: int) -> None:
        """The next camera set carries ``stamp_ns``; forget acks of earlier sets."""
        with self._cond:
            self._stamp_ns = stamp_ns
            self._acked = set()

    def ack(self, service: str, stamp_ns: int) -> bool:
        """Record a StepAck; True if it completes nothing stale (it is for the awaited set)."""
        with self._cond:
            if stamp_ns != self._stamp_ns or service not in self.participants:
                self.stale_acks += 1
                return False
            self._acked.add(service)
            self._cond.notify_all()
            return True

    def wait(self) -> bool:
        """Block until every participant acked the expected stamp; False after the timeout."""
        with self._cond:
            done = self._cond.wait_for(lambda: self.participants <= self._acked, timeout=self.timeout_s)
            if done:
                return True
            missing = frozenset(self.participants - self._acked)
            self.last_missing = missing
            self.timeouts += 1
            if missing not in self._logged:
                self._logged.add(missing)
                log.warning(
                    "lockstep: no StepAck from %s for stamp %d within %.2f s; continuing (logged once)",
                    sorted(missing), self._stamp_ns, self.timeout_s,
                )
            return False
