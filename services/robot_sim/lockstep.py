"""The lockstep barrier of DESIGN §4 Time: wait for every participant's StepAck of a tick.

Two kinds of participant: those robot_sim waits for after each camera set (perception: it acks
a set once it has published its results for it), and those it waits for after every control
tick (the executor: it acks each joint state once it has sent that tick's JointCommand, so its
commands arrive at the control rate in simulated time, DESIGN §5 executor, instead of once per
camera set while the simulation runs on between the sets).

robot_sim calls :meth:`LockstepBarrier.expect` with the tick's stamp and whether it is a camera
set *before* publishing anything of that tick (the joint state and the other sensors go out
first, and a participant may ack on them), publishes, then :meth:`LockstepBarrier.wait`.
Participants acknowledge with a StepAck carrying that stamp (acks for other stamps are ignored).
A wait that runs out of wall time is counted and logged once per participant set; the
simulation then goes on. A per-tick participant that missed a wait is not waited for again until
it acks some stamp (it is alive again): a dead executor costs one timeout, not one per tick.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Iterable

log = logging.getLogger("services.robot_sim.lockstep")


class LockstepBarrier:
    def __init__(self, participants: Iterable[str], timeout_s: float = 2.0, tick_participants: Iterable[str] = ()):
        self.participants = frozenset(p for p in participants if p)
        """Waited for after each camera set."""
        self.tick_participants = frozenset(p for p in tick_participants if p)
        """Waited for after every control tick (camera sets included)."""
        if timeout_s <= 0:
            raise ValueError(f"lockstep timeout must be positive, got {timeout_s}")
        self.timeout_s = float(timeout_s)
        self.timeouts = 0
        self.stale_acks = 0
        self.last_missing: frozenset[str] = frozenset()
        self._cond = threading.Condition()
        self._stamp_ns = -1
        self._awaited: frozenset[str] = frozenset()
        self._acked: set[str] = set()
        self._absent: set[str] = set()
        """Per-tick participants that missed a wait and have not acked since."""
        self._logged: set[frozenset[str]] = set()

    @property
    def waits_every_tick(self) -> bool:
        return bool(self.tick_participants)

    def expect(self, stamp_ns: int, camera_set: bool = True) -> None:
        """The next tick carries ``stamp_ns`` (a camera set or not); forget acks of earlier ticks."""
        with self._cond:
            self._stamp_ns = stamp_ns
            self._awaited = (self.participants if camera_set else frozenset()) | (self.tick_participants - self._absent)
            self._acked = set()

    def ack(self, service: str, stamp_ns: int) -> bool:
        """Record a StepAck; True if it completes nothing stale (it is for the awaited tick)."""
        with self._cond:
            if service in self._absent:
                self._absent.discard(service)
            if stamp_ns != self._stamp_ns or service not in self._awaited:
                self.stale_acks += 1
                return False
            self._acked.add(service)
            self._cond.notify_all()
            return True

    def wait(self) -> bool:
        """Block until every awaited participant acked the expected stamp; False after the timeout."""
        with self._cond:
            done = self._cond.wait_for(lambda: self._awaited <= self._acked, timeout=self.timeout_s)
            if done:
                return True
            missing = frozenset(self._awaited - self._acked)
            self.last_missing = missing
            self.timeouts += 1
            self._absent |= missing & self.tick_participants
            if missing not in self._logged:
                self._logged.add(missing)
                log.warning(
                    "lockstep: no StepAck from %s for stamp %d within %.2f s; continuing (logged once)",
                    sorted(missing), self._stamp_ns, self.timeout_s,
                )
            return False
