"""Where ARMAR-IIIb's hand grasps a flat disc lying on the table: a pinch across the rim.

The disc annotations (``grasp/data/objects.json``) were made with the human reference hand: its
palm over the disc, fingers spread along the far rim and the abducted thumb on the top face. The
ARMAR-IIIb hand has no thumb abduction: its thumb, on the proximal palm, flexes in the plane of
the fingers from pointing out of the palm towards the fingertips, and with the palm over a disc
it sticks 9 cm out of the palm into the table, while the fingers close beside the rim. What this
hand can do with a disc on a table is pinch it across the rim at mid-thickness: the thumb on the
near rim, the fingers on the far rim, the palm pitched so that the thumb's and the fingers' arcs
meet the rim from both sides (the disc's diameter is a chord between their reaches).

:func:`disc_pinch` finds that placement for one disc size: the robot hand pose in the object
frame (its pitch about the finger planes' normal and its position in the plane through the disc
axis; sideways, the line from the thumb to the middle of the fingers passes over the disc's centre,
so the pinch does not let it turn under its weight) at which the finger IK of §7.3.2 reproduces the rim contacts best, with every fingertip,
open or at its contact, above the table. A coarse grid at one pitch, then a local search
(Nelder–Mead) over pitch and position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from services.executor.embodiment import HandEmbodiment
from services.executor.finger_ik import HandIK

PITCH_START_RAD = np.radians(42.0)
"""The pitch of the coarse grid: the fingers point about this far below the table plane."""
FINGERTIP_RADIUS_M = 0.0085
"""Radius of the fingertip links (the MJCF capsules)."""
TABLE_CLEARANCE_M = 0.003
"""A fingertip's surface stays this far above the table (encoder offsets, calibration error): the
rim contacts lie at mid-thickness or, on a thin disc, as much higher as that needs."""
OUTER_FINGER_WEIGHT = 0.3
"""Weight of the ring and pinkie misses: they are shorter and, coupled, reach the rim less exactly."""
TABLE_WEIGHT = 10.0


@dataclass(frozen=True)
class DiscPinch:
    T_object_hand: np.ndarray
    """The robot hand frame in the disc's frame (origin at the disc centre, z along its axis)."""
    contacts: np.ndarray
    """(5, 3) rim contacts in the disc's frame: the thumb on the near rim, the fingers on the far rim."""
    miss_m: np.ndarray
    """(5,) distance of each fingertip the finger IK reaches from its contact (m)."""


def _rotation(pitch: float) -> np.ndarray:
    """Hand axes in the disc frame: fingers (z) forward (+x) and ``pitch`` below the table plane,
    the palm facing down and back, −y of the hand (radial, towards the index) along +y."""
    s, c = np.sin(pitch), np.cos(pitch)
    return np.array([[s, 0.0, c], [0.0, -1.0, 0.0], [c, 0.0, -s]])


def disc_pinch(hand: HandIK, embodiment: HandEmbodiment, radius: float, thickness: float) -> DiscPinch:
    """The rim pinch of a disc of ``radius`` and ``thickness`` (m) for this hand (see the module docstring)."""
    digit_y = np.array([hand.chains[d].origin[1] for d in hand.chains])
    lateral = 0.5 * float(np.mean(digit_y[1:]))
    y = lateral - digit_y  # each digit's plane, in the disc frame (the hand's y is the disc's −y)
    table = -thickness / 2 + FINGERTIP_RADIUS_M + TABLE_CLEARANCE_M
    contacts = np.zeros((5, 3))
    contacts[:, 1] = y
    contacts[:, 2] = min(max(table, 0.0), thickness / 2)
    rim = np.sqrt(np.maximum(radius ** 2 - y ** 2, 0.0))
    contacts[0, 0], contacts[1:, 0] = -rim[0], rim[1:]
    involved = np.ones(5, bool)
    weights = np.array([1.0, 1.0, 1.0, OUTER_FINGER_WEIGHT, OUTER_FINGER_WEIGHT])

    def pose(v: np.ndarray) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = _rotation(v[0])
        T[:3, 3] = [v[1], lateral, v[2]]
        return T

    def misses(v: np.ndarray) -> tuple[np.ndarray, float]:
        T = pose(v)
        targets = (contacts - T[:3, 3]) @ T[:3, :3]
        reached = hand.fingertips(hand.solve(targets, involved=involved))
        below = np.concatenate([table - (embodiment.fingertips_open @ T[:3, :3].T + T[:3, 3])[:, 2],
                                table - (reached @ T[:3, :3].T + T[:3, 3])[:, 2]])
        return np.linalg.norm(reached - targets, axis=1), float(np.sum(np.maximum(below, 0.0) ** 2))

    def cost(v: np.ndarray) -> float:
        miss, below = misses(v)
        return float(weights @ miss ** 2 + TABLE_WEIGHT * below)

    grid = [np.array([PITCH_START_RAD, px, pz]) for px in np.arange(-0.12, 0.005, 0.01)
            for pz in np.arange(0.12, 0.195, 0.01)]
    start = min(grid, key=cost)
    best = minimize(cost, start, method="Nelder-Mead",
                    options={"xatol": 2e-4, "fatol": 1e-10, "maxiter": 150, "initial_simplex": [
                        start, start + [0.1, 0, 0], start + [0, 0.01, 0], start + [0, 0, 0.01]]})
    return DiscPinch(T_object_hand=pose(best.x), contacts=contacts, miss_m=misses(best.x)[0])
