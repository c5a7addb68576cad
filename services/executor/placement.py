"""Where ARMAR-IIIb's hand grasps an object on the table that the human reference hand grasps
from above with its abducted thumb: a disc across its rim, a sphere in a power grasp.

The disc and sphere annotations (``grasp/data/objects.json``) were made with the human reference
hand: its palm over the object, fingers spread along the far side and the abducted thumb on the
top face (disc) or beside the object (sphere). The ARMAR-IIIb hand has no thumb abduction: its
thumb, on the proximal palm, flexes in the plane of the fingers from pointing out of the palm
towards the fingertips, and with the palm over the object it sticks 9 cm out of the palm into the
table, while the fingers close beside the rim or on top of the sphere. What this hand can do with
such an object on a table is pinch it between the thumb's and the fingers' arcs: the thumb on the
near side, the fingers on the far side, the palm pitched so that both arcs meet the object from
both sides. A disc is pinched across its rim at mid-thickness (its diameter is a chord between
their reaches); a sphere is held with the thumb and the fingers below its equator
(``SPHERE_HOLD_ELEVATION_RAD``), so that their contact normals carry its weight, and the palm over it.

:func:`disc_pinch` and :func:`sphere_power` find that placement for one object size: the robot
hand pose in the object frame (its pitch about the finger planes' normal and its position in the
plane through the object's vertical axis; sideways, the line from the thumb to the middle of the
fingers passes over the centre, so the pinch does not let it turn under its weight) at which the
finger IK of §7.3.2 reproduces the contacts best, with every fingertip, open or at its contact,
above the table (and, for the sphere, the palm and the knuckles outside it). A coarse grid, then a
local search (Nelder–Mead) over pitch and position.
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
SPHERE_HOLD_ELEVATION_RAD = np.radians(20.0)
"""A sphere's contacts lie this far below its equator (seen from its centre), or as much higher as
the table clearance needs."""
SPHERE_CLEARANCE_M = 0.005
"""The palm's grasping centre and the finger knuckles stay this far outside the sphere."""
OUTER_FINGER_WEIGHT = 0.3
"""Weight of the ring and pinkie misses: they are shorter and, coupled, reach the rim less exactly."""
TABLE_WEIGHT = 10.0
WRAP_TURNS_RAD = np.radians(np.arange(-30.0, 30.5, 1.0))
"""The turns of a cylinder wrap's hand in its palm plane that :func:`cylinder_wrap` considers."""


@dataclass(frozen=True)
class TablePinch:
    T_object_hand: np.ndarray
    """The robot hand frame in the object's frame (origin at its centre, z up along its axis)."""
    contacts: np.ndarray
    """(5, 3) contacts in the object's frame: the thumb on the near side, the fingers on the far side."""
    miss_m: np.ndarray
    """(5,) distance of each fingertip the finger IK reaches from its contact (m)."""


def _rotation(pitch: float) -> np.ndarray:
    """Hand axes in the object frame: fingers (z) forward (+x) and ``pitch`` below the table plane,
    the palm facing down and back, −y of the hand (radial, towards the index) along +y."""
    s, c = np.sin(pitch), np.cos(pitch)
    return np.array([[s, 0.0, c], [0.0, -1.0, 0.0], [c, 0.0, -s]])


def grip_line_lateral(hand: HandIK, involved: np.ndarray) -> float:
    """Where, across the hand (its y, m), the object's centre lies when the line from the thumb
    to the middle of the ``involved`` fingers (5 bools, thumb first) passes over it: halfway
    between the thumb's plane and the mean of the fingers' planes. A pinch holds an object by
    the friction at two opposing contacts; off that line its weight turns it about the line.
    ARMAR-IIIb's thumb flexes in a plane between the index and the middle finger, not in the
    middle of the four fingers as the human reference hand's palm centre assumes."""
    digits = list(hand.chains)
    fingers = [hand.chains[d].origin[1] for d, used in zip(digits[1:], involved[1:]) if used]
    if not fingers:
        raise ValueError("a grip line needs at least one involved finger besides the thumb")
    return 0.5 * (float(hand.chains[digits[0]].origin[1]) + float(np.mean(fingers)))


def _digit_planes(hand: HandIK) -> tuple[float, np.ndarray]:
    """The hand's sideways offset in the object frame (the thumb-to-fingers line over the centre,
    all four fingers) and each digit's plane y in the object frame (the hand's y is the object's −y)."""
    digit_y = np.array([hand.chains[d].origin[1] for d in hand.chains])
    lateral = grip_line_lateral(hand, np.ones(5, bool))
    return lateral, lateral - digit_y


def _pinch_pose(v: np.ndarray, lateral: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = _rotation(v[0])
    T[:3, 3] = [v[1], lateral, v[2]]
    return T


def _fit_pinch(hand: HandIK, embodiment: HandEmbodiment, contacts: np.ndarray, lateral: float, table: float,
               grid: list[np.ndarray], keep_out=None) -> TablePinch:
    """The hand pose (pitch, position; see the module docstring) at which the finger IK reaches
    ``contacts`` best with every fingertip, open or at its contact, above ``table`` (z, m) and,
    given ``keep_out`` (points (n, 3) in the object frame → penetration depths (n,), m), the
    hand's own points clear of the object."""
    involved = np.ones(5, bool)
    weights = np.array([1.0, 1.0, 1.0, OUTER_FINGER_WEIGHT, OUTER_FINGER_WEIGHT])
    inner = np.vstack([embodiment.palm_centre] + [hand.chains[d].origin for d in list(hand.chains)[1:]])

    def misses(v: np.ndarray) -> tuple[np.ndarray, float]:
        T = _pinch_pose(v, lateral)
        targets = (contacts - T[:3, 3]) @ T[:3, :3]
        reached = hand.fingertips(hand.solve(targets, involved=involved))
        below = np.concatenate([table - (embodiment.fingertips_open @ T[:3, :3].T + T[:3, 3])[:, 2],
                                table - (reached @ T[:3, :3].T + T[:3, 3])[:, 2]])
        inside = np.zeros(0) if keep_out is None else keep_out(inner @ T[:3, :3].T + T[:3, 3])
        violation = np.concatenate([np.maximum(below, 0.0), np.maximum(inside, 0.0)])
        return np.linalg.norm(reached - targets, axis=1), float(np.sum(violation ** 2))

    def cost(v: np.ndarray) -> float:
        miss, violation = misses(v)
        return float(weights @ miss ** 2 + TABLE_WEIGHT * violation)

    start = min(grid, key=cost)
    best = minimize(cost, start, method="Nelder-Mead",
                    options={"xatol": 2e-4, "fatol": 1e-10, "maxiter": 150, "initial_simplex": [
                        start, start + [0.1, 0, 0], start + [0, 0.01, 0], start + [0, 0, 0.01]]})
    return TablePinch(T_object_hand=_pinch_pose(best.x, lateral), contacts=contacts, miss_m=misses(best.x)[0])


def disc_pinch(hand: HandIK, embodiment: HandEmbodiment, radius: float, thickness: float) -> TablePinch:
    """The rim pinch of a disc of ``radius`` and ``thickness`` (m) for this hand (see the module docstring)."""
    lateral, y = _digit_planes(hand)
    table = -thickness / 2 + FINGERTIP_RADIUS_M + TABLE_CLEARANCE_M
    contacts = np.zeros((5, 3))
    contacts[:, 1] = y
    contacts[:, 2] = min(max(table, 0.0), thickness / 2)
    rim = np.sqrt(np.maximum(radius ** 2 - y ** 2, 0.0))
    contacts[0, 0], contacts[1:, 0] = -rim[0], rim[1:]
    grid = [np.array([PITCH_START_RAD, px, pz]) for px in np.arange(-0.12, 0.005, 0.01)
            for pz in np.arange(0.12, 0.195, 0.01)]
    return _fit_pinch(hand, embodiment, contacts, lateral, table, grid)


def sphere_power(hand: HandIK, embodiment: HandEmbodiment, radius: float) -> TablePinch:
    """The power grasp of a sphere of ``radius`` (m) resting on the table, for this hand: thumb and
    fingers below the equator on opposite sides, the palm over it (see the module docstring)."""
    lateral, y = _digit_planes(hand)
    table = -radius + FINGERTIP_RADIUS_M + TABLE_CLEARANCE_M
    circle = np.sqrt(np.maximum(radius ** 2 - y ** 2, 0.0))  # each digit plane's cut through the sphere
    height = np.maximum(-circle * np.sin(SPHERE_HOLD_ELEVATION_RAD), min(table, 0.0))
    contacts = np.column_stack([np.sqrt(np.maximum(circle ** 2 - height ** 2, 0.0)), y, height])
    contacts[0, 0] *= -1.0

    def inside(points: np.ndarray) -> np.ndarray:
        return radius + SPHERE_CLEARANCE_M - np.linalg.norm(points, axis=1)

    grid = [np.array([pitch, px, pz]) for pitch in np.radians([30.0, 45.0])
            for px in np.arange(-0.12, 0.005, 0.02) for pz in np.arange(0.10, 0.205, 0.02)]
    return _fit_pinch(hand, embodiment, contacts, lateral, table, grid, keep_out=inside)


def cylinder_wrap(embodiment: HandEmbodiment, T_object_hand: np.ndarray, height: float) -> np.ndarray:
    """The annotated volar wrap of an upright cylinder of ``height`` (m) moved just enough that the
    open hand stays ``TABLE_CLEARANCE_M`` above the table: the robot hand pose (object frame).

    The annotation puts the human palm centre at about the cylinder's mid-height. ARMAR-IIIb's palm
    is 9 cm across, its proximal part (palm 1, with the thumb on it) reaches 5–6 cm below the
    grasping centre on the pinkie side, so on a small cylinder it stands on the table short of its
    grasp pose, and the closing hand pushes it there (over 200 N in the simulator). The hand may
    turn in its palm plane (about its palm normal through the grasping centre, which keeps the
    palm against the cylinder's side and its contacts on the surface) and rise along the axis; of
    those poses (``WRAP_TURNS_RAD``, each with the least rise that clears the table) the one whose
    body moves least from the annotated pose (RMS over ``body_points``) is taken. Turning the
    fingers level clears the table with less rise than rising alone, which would put the thumb,
    on the proximal palm, over the top rim.
    """
    table = -height / 2 + TABLE_CLEARANCE_M
    points, radii, pivot = embodiment.body_points, embodiment.body_radii, embodiment.palm_centre
    annotated = points @ T_object_hand[:3, :3].T + T_object_hand[:3, 3]
    best, best_cost = T_object_hand, np.inf
    for turn in WRAP_TURNS_RAD:
        c, s = np.cos(turn), np.sin(turn)
        turned = np.eye(4)
        turned[:3, :3] = [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
        turned[:3, 3] = pivot - turned[:3, :3] @ pivot
        T = T_object_hand @ turned
        moved = points @ T[:3, :3].T + T[:3, 3]
        T[2, 3] += max(0.0, float(np.max(table - (moved[:, 2] - radii))))
        cost = float(np.sqrt(np.mean(np.sum((points @ T[:3, :3].T + T[:3, 3] - annotated) ** 2, axis=1))))
        if cost < best_cost:
            best, best_cost = T, cost
    return best
