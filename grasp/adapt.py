"""Adaptation of a grasp primitive to a new situation (thesis §7.5, §8.4.2, §8.5.2).

* Object pose: the DMP goals become the annotated grasp pose of the perceived object (§7.5).
* Object scale s: contacts move along the ray from the object centre (Eq 7.9,
  v_c' = v_m + s (v_c - v_m)); finger-spring and preshape contact-spring lengths scale by s;
  the contact stiffness is scaled by s_c = u s with u = 2 (§8.4.2: it counters the slow
  convergence of the preshape towards its equilibrium; we read "scaling factor for the
  adjustment of the contact springs" as a factor on their stiffness, since their lengths are
  already scaled by s).  All spring lengths are taken from the moved final configuration, so
  the moved contacts are the grasp equilibrium (the thesis: "the equilibrium grasp poses for
  preshape and enclose are modified accordingly").
* New contact points: the contact springs (zero length in enclose) align the fingertips with
  them; finger-spring and stabilisation lengths of the involved fingers follow (Eq 4.18).
* Hand size: stabilisation lengths and their limits scale by the hand-length ratio
  r_H = l_new / l_reference (§7.3.2, §8.5.2).
"""

from __future__ import annotations

import math

import numpy as np

from grasp.dmp import DMP, QuaternionDMP
from grasp.vsg import VSGParameters, finger_spring_lengths, stabilisation_spring_lengths

#: u of s_c = u s (§8.4.2).
CONTACT_SCALE_FACTOR = 2.0


def _positive(value: float, name: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return v


def _point(value: np.ndarray, name: str) -> np.ndarray:
    p = np.array(value, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{name}: expected a finite 3-vector, got {value!r}")
    return p


def scale_contacts(contacts: np.ndarray, object_centre: np.ndarray, scale: float) -> np.ndarray:
    """Eq 7.9: v_c' = v_m + s (v_c - v_m) for each contact (N, 3)."""
    c = _point(object_centre, "object_centre")
    return c + _positive(scale, "scale") * (np.asarray(contacts, dtype=float) - c)


def adapt_to_object_pose(
    hand: DMP, orientation: QuaternionDMP | None, grasp_position: np.ndarray,
    grasp_orientation: np.ndarray | None = None,
) -> None:
    """Set the hand-approach DMP goals to the object's annotated grasp pose (§7.5)."""
    hand.set_goal(_point(grasp_position, "grasp_position"))
    if grasp_orientation is not None:
        if orientation is None:
            raise ValueError("a grasp orientation needs an orientation DMP")
        orientation.set_goal(grasp_orientation)


def adapt_contacts(params: VSGParameters, contacts: np.ndarray) -> VSGParameters:
    """New contact points (5, 3) for the involved fingers (rows of uninvolved fingers are
    ignored: they keep their final positions).  Finger-spring and stabilisation lengths are
    taken from the new final configuration (Eq 4.18), so it is the grasp equilibrium."""
    new = np.array(contacts, dtype=float)
    if new.shape != (5, 3) or not np.all(np.isfinite(new)):
        raise ValueError(f"contacts: expected a finite (5, 3) array, got shape {new.shape}")
    final = np.where(params.fingers_involved[:, None], new, params.contacts)
    return params.replace(
        contacts=final,
        finger_lengths=finger_spring_lengths(final),
        stabilisation_lengths=stabilisation_spring_lengths(final),
    )


def adapt_to_scale(
    params: VSGParameters, scale: float, object_centre: np.ndarray | None = None,
    contact_scale_factor: float = CONTACT_SCALE_FACTOR,
) -> VSGParameters:
    """Adapt a VSG instance learned on the reference object to an object of scale s (§8.4.2).

    The involved contacts move by Eq 7.9 about ``object_centre`` (default: the instance's
    object centre), so finger springs between involved fingers scale by exactly s; springs to
    uninvolved fingers take their lengths from the new final configuration.  Preshape lengths
    scale by s and the contact stiffness by s_c = u s.
    """
    s = _positive(scale, "scale")
    u = _positive(contact_scale_factor, "contact_scale_factor")
    centre = params.object_centre if object_centre is None else _point(object_centre, "object_centre")
    adapted = adapt_contacts(params, scale_contacts(params.contacts, centre, s))
    return adapted.replace(
        preshape_lengths=s * params.preshape_lengths,
        object_centre=centre,
        contact_scale=params.contact_scale * u * s,
    )


def adapt_to_hand_size(params: VSGParameters, hand_length_ratio: float) -> VSGParameters:
    """Scale stabilisation lengths and limits by r_H = l_new / l_reference (§8.5.2)."""
    r = _positive(hand_length_ratio, "hand_length_ratio")
    return params.replace(
        stabilisation_lengths=r * params.stabilisation_lengths,
        stabilisation_min=r * params.stabilisation_min,
        stabilisation_max=r * params.stabilisation_max,
    )
