"""Joint commands by name (DESIGN §4 *who commands what*): latest target per joint, limits enforced.

Every commandable name is one position actuator of the robot: the actuator's own name, or the
name of the joint it drives (arm, head, hip and platform joints are commanded by joint name; the
eight hand actuators by actuator name). A command's targets are clamped to the actuator's control
range; a clamp, an unknown name and a joint claimed by a second ``source`` are counted and logged
once per joint. A velocity given with a position is a feed-forward: the target moves on at that
velocity for at most :data:`VELOCITY_HOLD_S` after the command (so a silent commander cannot run a
joint away), always inside the limits.
"""

from __future__ import annotations

import logging
import threading
from collections import Counter
from dataclasses import dataclass, field
from collections.abc import Sequence

import numpy as np

from proto import JointCommand

VELOCITY_HOLD_S = 0.1
"""How long (s of simulation time) a commanded velocity keeps moving the target."""

log = logging.getLogger("services.robot_sim.actuation")


@dataclass
class CommandOutcome:
    """What became of one JointCommand: how many targets applied, clamped, and which names were unknown."""

    applied: int = 0
    clamped: list[str] = field(default_factory=list)
    unknown: list[str] = field(default_factory=list)
    conflicts: list[str] = field(default_factory=list)
    rejected: str = ""


class CommandTable:
    """The latest position (and velocity) target of every commandable joint (thread-safe).

    ``names[i]`` is commanded through actuator ``actuator_ids[i]`` with limits
    ``lower[i] .. upper[i]``; ``aliases`` maps further accepted names (the driven joint's name)
    to the same index.
    """

    def __init__(
        self,
        names: Sequence[str],
        lower: np.ndarray,
        upper: np.ndarray,
        initial: np.ndarray,
        aliases: dict[str, int] | None = None,
    ):
        self.names = list(names)
        self.lower = np.asarray(lower, float)
        self.upper = np.asarray(upper, float)
        self._initial = np.clip(np.asarray(initial, float), self.lower, self.upper)
        self._index = {n: i for i, n in enumerate(self.names)}
        self._index.update(aliases or {})
        self._lock = threading.Lock()
        self.counts: Counter = Counter()
        self._logged: set[tuple[str, str]] = set()
        self.reset()

    def reset(self) -> None:
        """Back to the initial targets with no velocity, no owners and zero counters."""
        with self._lock:
            self._position = self._initial.copy()
            self._velocity = np.zeros(len(self.names))
            self._stamp_s = np.zeros(len(self.names))
            self._owner: list[str] = [""] * len(self.names)
            self.counts.clear()
            self._logged.clear()

    def _once(self, kind: str, name: str, message: str, *args: object) -> None:
        if (kind, name) not in self._logged:
            self._logged.add((kind, name))
            log.warning(message, *args)

    def submit(self, command: JointCommand, now_s: float) -> CommandOutcome:
        """Apply a (validated) JointCommand at simulation time ``now_s``."""
        outcome = CommandOutcome()
        names, position = list(command.names), np.asarray(command.position, float)
        velocity = np.asarray(command.velocity, float) if len(command.velocity) else np.zeros(len(names))
        if len(position) != len(names) or len(velocity) != len(names):
            outcome.rejected = "names, position and velocity must have the same length"
            self.counts["rejected"] += 1
            return outcome
        if not (np.isfinite(position).all() and np.isfinite(velocity).all()):
            outcome.rejected = "positions and velocities must be finite"
            self.counts["rejected"] += 1
            return outcome
        source = command.source or "?"
        with self._lock:
            for name, p, v in zip(names, position, velocity):
                i = self._index.get(name)
                if i is None:
                    outcome.unknown.append(name)
                    self.counts["unknown"] += 1
                    self._once("unknown", name, "JointCommand from %s names unknown joint %r (dropped)", source, name)
                    continue
                canonical = self.names[i]
                owner = self._owner[i]
                if owner and owner != source:
                    outcome.conflicts.append(canonical)
                    self.counts["conflicts"] += 1
                    self._once("conflict", canonical, "joint %r is commanded by %r and %r", canonical, owner, source)
                self._owner[i] = source
                clipped = min(max(p, self.lower[i]), self.upper[i])
                if clipped != p:
                    outcome.clamped.append(canonical)
                    self.counts["clamped"] += 1
                    self._once(
                        "clamp", canonical, "target %.4f of %r is outside [%.4f, %.4f]: clamped (logged once)",
                        p, canonical, self.lower[i], self.upper[i],
                    )
                self._position[i] = clipped
                self._velocity[i] = v
                self._stamp_s[i] = now_s
                outcome.applied += 1
        self.counts["applied"] += outcome.applied
        return outcome

    def targets(self, now_s: float) -> np.ndarray:
        """Position targets at ``now_s``: last target plus velocity feed-forward, within limits."""
        with self._lock:
            elapsed = np.clip(now_s - self._stamp_s, 0.0, VELOCITY_HOLD_S)
            return np.clip(self._position + self._velocity * elapsed, self.lower, self.upper)
