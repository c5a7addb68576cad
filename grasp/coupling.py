"""Coupling between hand transport and grip (thesis §4.5, Eq 4.31, and §7.5.1, Eq 7.10).

Phase coupling (Eq 4.31).  One canonical phase s (Eq 4.30) drives the hand DMP and the VSG: the
VSG's only time-varying functional, the contact stiffness of Eq 4.25, is evaluated at the VSG
time obtained from the phase.  The thesis prints the map as t = s T_e / tau; we use the exact
inverse of the canonical solution, t = -T_e ln(s) / alpha, which is the VSG reference time that
the unperturbed phase has reached (s = exp(-alpha t / tau), the movement ends at t = tau), so
the VSG reaches its grasp equilibrium when the DMP reaches its goal, and a slowed phase slows
the fingers with the hand.

Distance coupling (Eq 7.10).  While the hand is still a distance d_g = ||x_H - x_g|| from its
grasp pose, each involved fingertip gets an extra force along its contact spring, away from the
contact point:  f_i = gain (kc_i / kc_1) d_g u_i,  u_i = (x_i - x_c_i) / ||x_i - x_c_i||.
The ratio kc_i / kc_1 keeps the thumb/virtual-finger balance; the force vanishes at the goal
(d_g -> 0), so the grasp equilibrium is unchanged.  With the default gain = kc_1 the force is
kc_i d_g u_i: in enclose it holds every involved fingertip about d_g away from its contact.
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-12


def vsg_time_from_phase(s: np.ndarray | float, t_end: float, alpha: float) -> np.ndarray:
    """VSG reference time reached at phase s (Eq 4.31 with the exact canonical inverse), s."""
    return -t_end * np.log(np.maximum(np.asarray(s, dtype=float), 1e-300)) / alpha


def hand_object_distance(hand_position: np.ndarray, grasp_position: np.ndarray) -> float:
    """d_g = ||x_H - x_g|| (m)."""
    return float(np.linalg.norm(np.asarray(hand_position, float) - np.asarray(grasp_position, float)))


def distance_coupling_force(
    fingertips: np.ndarray,
    contacts: np.ndarray,
    contact_constants: np.ndarray,
    distance: float,
    gain: float | None = None,
) -> np.ndarray:
    """Extra contact-spring force of Eq 7.10 on each fingertip, shape (5, 3).

    ``contact_constants`` are the saturated kc_i (0 for uninvolved fingers, which get no
    force); ``gain`` defaults to kc_1 (see the module docstring).
    """
    kc = np.asarray(contact_constants, dtype=float)
    if kc[0] <= 0:
        raise ValueError("distance coupling needs a positive thumb contact constant kc_1")
    gain = kc[0] if gain is None else float(gain)
    away = np.asarray(fingertips, float) - np.asarray(contacts, float)
    norm = np.linalg.norm(away, axis=-1, keepdims=True)
    unit = away / np.maximum(norm, _EPS)
    return (gain * kc / kc[0] * max(float(distance), 0.0))[:, None] * unit
