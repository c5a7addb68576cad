"""Active gaze: the eyes and the neck follow the tracked hand (DESIGN §5 perception).

The thesis needed two demonstrations, one to record the arm in the wide views and one to
track the fingers in the foveal views; here the head follows the hand during the one
demonstration so that the foveal views keep it in view. The target (hand position, base
frame) is projected into each foveal camera with the pose that came with its frame; the
horizontal angle of each projection drives that eye's pan, the mean vertical angle the
common eye tilt. The neck takes over slowly whatever the eyes carry off-centre (yaw for
the mean pan, pitch for the tilt), the eyes giving it back, so the eyes stay inside their
small ranges. Every increment goes through a dead band, a gain below one (no overshoot
with the servo lag) and a rate limit, and every target is clipped to the joint limits.

Signs (reference §1.3): Eye_* and Neck_3_Yaw + = look right; Cameras + = look up;
Neck_1_Pitch + = nod forward (look down).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

GAZE_JOINTS = ("Neck_1_Pitch", "Neck_3_Yaw", "Cameras", "Eye_Left", "Eye_Right")

DEFAULT_LIMITS = {
    "Neck_1_Pitch": (-0.7854, 0.6458),
    "Neck_3_Yaw": (-2.0944, 2.0944),
    "Cameras": (-0.3491, 0.0873),
    "Eye_Left": (-0.5236, 0.5236),
    "Eye_Right": (-0.5236, 0.5236),
}
"""Joint limits (rad) of the ARMAR-IIIb model (reference §1.3)."""


@dataclass
class GazeController:
    """Proportional gaze control with dead band and rate limit; :meth:`update` returns new joint targets."""

    eye_gain: float = 0.5
    neck_gain: float = 0.15
    dead_band_rad: float = 0.004
    max_rate_rad_s: float = 1.5
    limits: dict[str, tuple[float, float]] = field(default_factory=lambda: dict(DEFAULT_LIMITS))
    targets: dict[str, float] = field(default_factory=dict)

    def reset(self, positions: dict[str, float]) -> None:
        """Start from the measured joint positions."""
        self.targets = {name: float(positions[name]) for name in GAZE_JOINTS if name in positions}

    @property
    def ready(self) -> bool:
        return all(name in self.targets for name in GAZE_JOINTS)

    def update(self, target: np.ndarray, cameras: dict[str, tuple[np.ndarray, np.ndarray]], dt_s: float) -> dict[str, float]:
        """New targets for :data:`GAZE_JOINTS` given the point to look at (base frame) and
        ``cameras`` = {"left": (K, T_base_cam), "right": (K, T_base_cam)} of the foveal views."""
        if not self.ready:
            raise RuntimeError("GazeController.reset must be given the joint positions first")
        errors = {}
        for eye, (K, T) in cameras.items():
            p = (np.asarray(target, float) - T[:3, 3]) @ T[:3, :3]
            if p[2] <= 0.05:
                continue
            errors[eye] = (np.arctan2(p[0], p[2]), np.arctan2(-p[1], p[2]))  # (right, up)
        if not errors:
            return dict(self.targets)
        step = {name: 0.0 for name in GAZE_JOINTS}
        for eye, joint in (("left", "Eye_Left"), ("right", "Eye_Right")):
            if eye in errors:
                step[joint] += self._band(errors[eye][0]) * self.eye_gain
        up = float(np.mean([e[1] for e in errors.values()]))
        step["Cameras"] += self._band(up) * self.eye_gain
        # the neck takes over the eyes' mean pan and the tilt's offset from its mid-range
        mean_pan = 0.5 * (self.targets["Eye_Left"] + self.targets["Eye_Right"])
        yaw = self.neck_gain * mean_pan
        step["Neck_3_Yaw"] += yaw
        step["Eye_Left"] -= yaw
        step["Eye_Right"] -= yaw
        lo, hi = self.limits["Cameras"]
        tilt_offset = self.targets["Cameras"] - 0.5 * (lo + hi)
        pitch = self.neck_gain * tilt_offset
        step["Neck_1_Pitch"] -= pitch
        step["Cameras"] -= pitch
        max_step = self.max_rate_rad_s * max(dt_s, 1e-3)
        for name in GAZE_JOINTS:
            lo, hi = self.limits[name]
            value = self.targets[name] + float(np.clip(step[name], -max_step, max_step))
            self.targets[name] = float(np.clip(value, lo, hi))
        return dict(self.targets)

    def _band(self, angle: float) -> float:
        """The angle less the dead band (0 inside it), so small errors do not make the head hunt."""
        return float(np.sign(angle) * max(abs(angle) - self.dead_band_rad, 0.0))
