"""The Table 8.2 type a demonstrated grasp shows, from its final fingertip layout.

An unlabelled demonstration that no primitive's model claims is a new grasp (§7.4.1); the thesis
asks the demonstrator for its type (A.4). Without one, the learner names the new primitive after
the type whose fingertip layout is nearest to the demonstration's final configuration: the type
picks the fingers the primitive drives and the annotated grasp pose the executor goes to.

The comparison is frame-free: the ten pairwise fingertip distances (:func:`layout_distances`), so
that the markerless hand frame (Eq 5.24, from the fingertips themselves) and the annotation's hand
frame need not agree. Two sets of layouts:

* :func:`object_layouts`: when the demonstrated object is known, each type annotated on it as a
  human hand of the demonstrator's size grasps it: involved fingertips one tip radius off their
  contacts along the surface normal, the others at their annotated rest positions. In subject
  metres (the contacts lie on the object, whatever the hand).
* :func:`reference_layouts`: otherwise each type's reference layout on its reference object
  (``grasp.taxonomy.reference_grasp``), on the reference hand.

On the simulator's stereo-like demonstrations (``bench.demos.synthetic_demo``, eight of each type)
the object's own layouts tag 0.95 of them right, the reference layouts 0.24 (an object's size
against the reference object's changes every distance). The simulated demonstrator grasps at
these annotations (jittered), so 0.95 is what the rule achieves on that data, not a human's."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

from grasp import taxonomy
from grasp.humanhand import HumanHand
from grasp.objects import ObjectModel

_PAIRS = np.triu_indices(5, 1)


def layout_distances(configuration: np.ndarray) -> np.ndarray:
    """The ten pairwise distances (m) between the five fingertips of a (5, 3) configuration."""
    c = np.asarray(configuration, dtype=float)
    i, j = _PAIRS
    return np.linalg.norm(c[i] - c[j], axis=1)


def annotated_layout(obj: ObjectModel, grasp_type: str, hand: HumanHand) -> np.ndarray:
    """(5, 3) fingertip centres (object frame, m) of ``grasp_type`` as annotated on ``obj``,
    grasped by ``hand``: involved fingertips at their contact plus the tip radius along the
    surface normal, the others at their annotated rest positions scaled to the hand."""
    annotation = obj.grasps[grasp_type]
    involved = np.asarray(annotation.involved, bool)
    tips = np.empty((5, 3))
    normals = obj.surface_normal(annotation.contacts[involved])
    tips[involved] = annotation.contacts[involved] + hand.tip_radii[involved, None] * normals
    rest_hand = annotation.rest_positions_hand * hand.scale
    pose = annotation.hand_pose
    tips[~involved] = rest_hand[~involved] @ pose[:3, :3].T + pose[:3, 3]
    return tips


def object_layouts(obj: ObjectModel, hand: HumanHand) -> dict[str, np.ndarray]:
    """:func:`annotated_layout` of every type annotated on ``obj``."""
    return {t: annotated_layout(obj, t, hand) for t in obj.grasp_types}


def reference_layouts(candidates: Iterable[str] = taxonomy.TABLE_8_2_TYPES) -> dict[str, np.ndarray]:
    """Each candidate type's reference final configuration (reference hand and object, m)."""
    return {t: taxonomy.reference_grasp(t).final_configuration for t in candidates}


def nearest_grasp_type(final_configuration: np.ndarray, layouts: Mapping[str, np.ndarray],
                       observed: np.ndarray | None = None) -> str:
    """The type in ``layouts`` whose (5, 3) layout has the pairwise fingertip distances nearest
    (Euclidean over the pairs, m) to those of ``final_configuration`` (5, 3, same units and hand).

    ``observed`` (5,) bool: the fingertips whose final position was seen (the others were
    carried along with the hand through a tracking gap, so they show where the tracker last saw
    them, not the grasp); only pairs of observed fingertips are compared. With fewer than two
    observed, all pairs are."""
    if not layouts:
        raise ValueError("no candidate grasp types")
    i, j = _PAIRS
    pairs = np.ones(i.size, bool)
    if observed is not None and np.count_nonzero(observed) >= 2:
        seen = np.asarray(observed, bool)
        pairs = seen[i] & seen[j]
    own = layout_distances(final_configuration)[pairs]
    scores = {t: float(np.linalg.norm(own - layout_distances(layout)[pairs])) for t, layout in layouts.items()}
    return min(scores, key=scores.get)
