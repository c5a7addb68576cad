"""Normalisation of demonstrated fingertip movements to the reference hand (thesis §7.3.2).

Fingertip trajectories are captured in the task space; converting them to the Master Motor
Map reference means scaling them by the hand-length ratio ``r_H = l_H,h / l_H,mmm``, both
lengths measured from the hand's base to the tip of the middle finger. The reference (MMM)
hand is defined once, in ``grasp.humanhand`` (``REFERENCE_HAND_LENGTH``).
"""

from __future__ import annotations

import numpy as np

from grasp.demo import HAND_LENGTH_RANGE_M, DemonstrationError
from grasp.humanhand import REFERENCE_HAND_LENGTH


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
