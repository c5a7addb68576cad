"""Small known-phase trajectories for the estimation tests (not the shared synth generator:
these exist so segmentation and frames can be tested with exactly known Tpre and Tend)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from grasp.demo import Demonstration


def minimum_jerk(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk position profile 10τ³ − 15τ⁴ + 6τ⁵ on τ ∈ [0, 1], clipped outside."""
    tau = np.clip(tau, 0.0, 1.0)
    return 10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5


def known_phase_demo(rate_hz: float = 100.0, noise_m: float = 0.0, seed: int = 0,
                     t_start: float = 0.3, t_pre: float = 1.0, t_end: float = 1.5,
                     duration: float = 2.0, with_markers: bool = False,
                     lift_after_end: bool = True) -> Demonstration:
    """Hand transport (minimum jerk, t_start → t_end), fingers opening to maximal aperture at
    t_pre and closing onto the contact layout at t_end, then a hold (and lift) phase."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 1.0 / rate_hz)
    p0, p1 = np.array([0.3, -0.3, 0.9]), np.array([0.55, 0.05, 1.0])
    s = minimum_jerk((t - t_start) / (t_end - t_start))[:, None]
    hand = p0 + s * (p1 - p0)
    if lift_after_end:
        hand[:, 2] += 0.1 * minimum_jerk((t - t_end - 0.1) / 0.4)
    rest = np.array([[0.03, 0.05, 0.06], [0.0, 0.02, 0.10], [0.0, 0.0, 0.105],
                     [0.0, -0.02, 0.10], [0.0, -0.04, 0.09]])
    contact = np.array([[0.05, 0.02, 0.06], [0.05, 0.02, 0.11], [0.05, 0.0, 0.115],
                        [0.05, -0.02, 0.11], [0.05, -0.04, 0.10]])
    opened = contact.copy()
    opened[0] += [-0.02, 0.04, -0.02]
    opened[1:] += [-0.01, 0.0, 0.03]
    a = minimum_jerk((t - t_start) / (t_pre - t_start))[:, None, None]
    b = minimum_jerk((t - t_pre) / (t_end - t_pre))[:, None, None]
    G = rest + a * (opened - rest) + b * (contact - opened)
    rot = Rotation.from_euler("xyz", np.outer(s[:, 0], [0.2, -0.4, 0.6]) + [0.1, 0.2, 0.3])
    R = rot.as_matrix()
    tips = np.einsum("tij,tfj->tfi", R, G) + hand[:, None, :]
    q = rot.as_quat()
    quat = np.concatenate([q[:, 3:], q[:, :3]], axis=1)
    markers = {}
    if with_markers:
        local = {"RPM": [0, 0, 0], "RMI": [0, 0, -0.05], "RPTS": [0, 0.04, 0.0],
                 "RPPS": [0, -0.04, 0.0]}
        markers = {k: np.einsum("tij,j->ti", R, np.array(v, float)) + hand
                   for k, v in local.items()}
    if noise_m:
        tips = tips + rng.normal(0, noise_m, tips.shape)
        hand = hand + rng.normal(0, noise_m, hand.shape)
        markers = {k: v + rng.normal(0, noise_m, v.shape) for k, v in markers.items()}
    return Demonstration(t=t, hand_position=hand, fingertips=tips, hand_orientation=quat,
                         markers=markers, source="mocap" if with_markers else "stereo",
                         hand_length_m=0.19, object_position=p1 + R[-1] @ contact.mean(axis=0))
