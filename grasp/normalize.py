"""Normalisation of demonstrated fingertip movements to the reference hand (thesis §7.3.2).

Fingertip trajectories are captured in the task space; converting them to the Master Motor
Map reference means scaling them by the hand-length ratio ``r_H = l_H,h / l_H,mmm``, both
lengths measured from the hand's base to the tip of the middle finger. The reference (MMM)
hand is defined once, in ``grasp.humanhand`` (``REFERENCE_HAND_LENGTH``).
"""

from __future__ import annotations

import numpy as np

from grasp.demo import HAND_LENGTH_RANGE_M, DemonstrationError
from grasp.humanhand import REFERENCE_HAND_LENGTH, HumanHand


def hand_length_ratio(hand_length_m: float) -> float:
    """r_H = l_H,h / l_H,mmm of §7.3.2 for a subject hand of ``hand_length_m`` metres."""
    lo, hi = HAND_LENGTH_RANGE_M
    if not (np.isfinite(hand_length_m) and lo <= hand_length_m <= hi):
        raise DemonstrationError(f"hand length {hand_length_m!r} m outside [{lo}, {hi}] m")
    return float(hand_length_m) / REFERENCE_HAND_LENGTH


def to_reference_hand(G: np.ndarray, hand_length_m: float) -> np.ndarray:
    """In-hand fingertip positions (..., 3) of a subject hand, scaled to the reference hand."""
    return np.asarray(G, dtype=float) / hand_length_ratio(hand_length_m)


def from_reference_hand(G_ref: np.ndarray, hand_length_m: float) -> np.ndarray:
    """Inverse of :func:`to_reference_hand`: reference-hand positions scaled to a subject hand."""
    return np.asarray(G_ref, dtype=float) * hand_length_ratio(hand_length_m)


def reference_relaxed_fingertips() -> np.ndarray:
    """(5, 3) fingertip positions of the reference hand's relaxed posture in its hand frame
    (origin at the palm centre, where the markerless hand track is), metres."""
    hand = HumanHand(1.0)
    return hand.fingertips(hand.rest_posture())


def estimate_hand_length(G_relaxed: np.ndarray) -> float:
    """Hand length l_H,h (§7.3.2, m) of an observed subject from the fingertip positions
    (n, 5, 3) of the relaxed hand held still before the reach (palm-relative or in any frame).

    The fingertips' median positions over the frames (robust to tracking outliers; the noise
    averages out, which matters: 4 mm of noise lengthens a 25 mm fingertip distance by 7 %) give
    ten pairwise distances, compared with those of the reference hand's relaxed posture
    (:func:`reference_relaxed_fingertips`): their least-squares scale times the reference
    length. Only fingertips enter: the markerless palm centre (the skin blob's
    distance-transform maximum, triangulated) sits about 3 cm off the palm of the hand model
    toward the fingers, which made palm-to-fingertip distances 30 % short and the hand 30 % small.

    Raises:
        DemonstrationError: no finite frame, or an estimate outside the plausible range.
    """
    G = np.asarray(G_relaxed, dtype=float)
    if G.ndim != 3 or G.shape[1:] != (5, 3):
        raise ValueError(f"expected (n, 5, 3) fingertip positions, got {G.shape}")
    G = G[np.isfinite(G).all(axis=(1, 2))]
    if not len(G):
        raise DemonstrationError("no frame of the relaxed hand to estimate the hand length from")
    still = np.median(G, axis=0)
    i, j = np.triu_indices(5, 1)
    d = np.linalg.norm(still[i] - still[j], axis=1)
    relaxed = reference_relaxed_fingertips()
    ref = np.linalg.norm(relaxed[i] - relaxed[j], axis=1)
    length = float(d @ ref / (ref @ ref)) * REFERENCE_HAND_LENGTH
    lo, hi = HAND_LENGTH_RANGE_M
    if not lo <= length <= hi:
        raise DemonstrationError(f"estimated hand length {length:.3f} m outside [{lo}, {hi}] m: "
                                 "the hand was not relaxed and open before the reach")
    return length
