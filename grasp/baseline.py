"""Baseline for comparison: fingertip DMPs after Kroemer et al. (2010), thesis §8.3.1.

One transformation system per fingertip coordinate (15 for five fingertips, about 10 basis
functions each, 150 weights), learned from one demonstration and adapted to a new object by
moving each fingertip's goal to its new contact point.  The systems are independent: a force
on one fingertip does not move the others (the point the thesis makes in §8.4.3).
"""

from __future__ import annotations

import numpy as np

from grasp.dmp import DMP


class FingertipDMPs:
    """15 independent DMP coordinates for the five fingertips (hand frame, metres)."""

    def __init__(self, n_basis: int = 10, **dmp_options: float) -> None:
        self.dmp = DMP(15, n_basis, **dmp_options)

    def fit(self, times: np.ndarray, fingertips: np.ndarray) -> "FingertipDMPs":
        """Learn from a demonstration: times (T,), fingertips (T, 5, 3)."""
        f = np.asarray(fingertips, dtype=float)
        if f.ndim != 3 or f.shape[1:] != (5, 3):
            raise ValueError(f"fingertips: expected (T, 5, 3), got {f.shape}")
        self.dmp.fit(times, f.reshape(len(f), 15))
        return self

    @property
    def goals(self) -> np.ndarray:
        return self.dmp.goal.reshape(5, 3).copy()

    @property
    def starts(self) -> np.ndarray:
        return self.dmp.start.reshape(5, 3).copy()

    def set_goals(self, goals: np.ndarray) -> None:
        """Adapt to new contact points (5, 3): the goal of each fingertip's systems moves."""
        self.dmp.set_goal(np.asarray(goals, dtype=float).reshape(15))

    def set_starts(self, starts: np.ndarray) -> None:
        self.dmp.set_start(np.asarray(starts, dtype=float).reshape(15))

    def rollout(
        self, dt: float, duration: float | None = None, external: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Reproduce; external (n_steps, 5, 3) m/s^2.  Returns times and fingertips (T, 5, 3)."""
        ext = None if external is None else np.asarray(external, dtype=float).reshape(-1, 15)
        t, y = self.dmp.rollout(dt, duration, ext)
        return t, y.reshape(-1, 5, 3)
