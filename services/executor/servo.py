"""Position-based visual servoing of the hand (after Vahrenkamp et al. 2008; thesis §7.5.1).

The robot sees its own hand through the red wrist marker and the object through the same
cameras, so a camera calibration error shifts both alike and cancels in their difference.
The kinematic hand target (what arm IK is asked for) is corrected by the visually measured
hand-to-target error until that error is within tolerance:

    e = x_target_visual − x_hand_visual        (both triangulated from the same views)
    x_command ← x_hand_kinematic + clip(λ e)   (λ ≤ 1: a damped step, bounded per tick)

``x_hand_visual`` is the hand frame origin derived from the perceived marker and the
marker's fixed offset in the hand frame, rotated by the kinematic hand orientation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def hand_from_marker(marker_position: np.ndarray, R_base_hand: np.ndarray, marker_in_hand: np.ndarray) -> np.ndarray:
    """The hand frame origin (base frame, m) from the seen marker centre and its known offset."""
    return np.asarray(marker_position, dtype=float) - np.asarray(R_base_hand) @ np.asarray(marker_in_hand)


@dataclass
class PositionServo:
    """A damped, step-bounded position servo loop on the visual hand-to-target error."""

    gain: float = 0.5
    """λ: the fraction of the visual error corrected per update (0 < λ ≤ 1)."""
    max_step_m: float = 0.01
    """The largest correction of the kinematic target per update (m)."""
    tolerance_m: float = 0.003
    """Visual error below which the hand counts as in place (m)."""

    def __post_init__(self) -> None:
        if not 0 < self.gain <= 1:
            raise ValueError("servo gain must lie in (0, 1]")
        if self.max_step_m <= 0 or self.tolerance_m <= 0:
            raise ValueError("servo step and tolerance must be positive")

    def error(self, target_visual: np.ndarray, hand_visual: np.ndarray) -> np.ndarray:
        """The visual hand-to-target error e (m, base frame)."""
        return np.asarray(target_visual, dtype=float) - np.asarray(hand_visual, dtype=float)

    def converged(self, target_visual: np.ndarray, hand_visual: np.ndarray) -> bool:
        return float(np.linalg.norm(self.error(target_visual, hand_visual))) <= self.tolerance_m

    def command(self, target_visual: np.ndarray, hand_visual: np.ndarray, hand_kinematic: np.ndarray) -> np.ndarray:
        """The corrected kinematic hand target: x_hand_kinematic + clip(λ e)."""
        step = self.gain * self.error(target_visual, hand_visual)
        norm = float(np.linalg.norm(step))
        if norm > self.max_step_m:
            step *= self.max_step_m / norm
        return np.asarray(hand_kinematic, dtype=float) + step
