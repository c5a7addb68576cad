"""Initial fingertip labelling on the open hand (thesis §5.3.5, Initialization).

The hand is assumed open, palm towards the camera and upright. The palm is the thickest
part of the skin blob (the maximum of its distance transform); fingertip candidates are
maximum Hough bins well outside the palm. For a right hand the thumb is the right-most
candidate and the others follow by a counter-clockwise line sweep in polar coordinates
around the palm centre (as seen in the image, y up); for a left hand the thumb is the
left-most candidate and the sweep runs clockwise. Result order: thumb, index, middle,
ring, pinkie.
"""

from __future__ import annotations

import cv2
import numpy as np


def palm_centre(mask: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Palm centre (x, y) px, palm radius px (largest inscribed circle) and the distance transform."""
    dist = cv2.distanceTransform((mask > 0).astype(np.uint8), cv2.DIST_L2, 5)
    _, radius, _, loc = cv2.minMaxLoc(dist)
    return np.array(loc, np.float64), float(radius), dist


def finger_radius(dist: np.ndarray, centre: np.ndarray, palm_radius: float, quantile: float = 0.35) -> float:
    """A finger's half width (px): a low quantile of the distance-transform ridge outside the palm."""
    ridge = (dist >= cv2.dilate(dist, np.ones((3, 3), np.uint8))) & (dist > 1.5)
    ys, xs = np.nonzero(ridge)
    far = np.hypot(xs - centre[0], ys - centre[1]) > 1.4 * palm_radius
    if far.sum() < 5:
        return max(2.0, 0.22 * palm_radius)
    return float(np.quantile(dist[ys[far], xs[far]], quantile))


def sweep_order(points: np.ndarray, centre: np.ndarray, handedness: str) -> np.ndarray:
    """Indices of ``points`` (N, 2) in thumb-first line-sweep order (right: CCW from the right-most)."""
    if handedness not in ("right", "left"):
        raise ValueError(f"handedness must be 'right' or 'left', got {handedness!r}")
    points = np.asarray(points, np.float64)
    angle = np.arctan2(-(points[:, 1] - centre[1]), points[:, 0] - centre[0])  # image y points down
    if handedness == "right":
        thumb = int(np.argmax(points[:, 0]))
        rel = np.mod(angle - angle[thumb], 2 * np.pi)
    else:
        thumb = int(np.argmin(points[:, 0]))
        rel = np.mod(angle[thumb] - angle, 2 * np.pi)
    return np.argsort(rel, kind="stable")


def select_candidates(
    positions: np.ndarray, values: np.ndarray, centre: np.ndarray, palm_radius: float, n: int = 5, min_factor: float = 1.3
) -> np.ndarray:
    """Indices of the ``n`` strongest peaks lying farther than ``min_factor`` palm radii from the palm centre."""
    dist = np.hypot(positions[:, 0] - centre[0], positions[:, 1] - centre[1])
    idx = np.nonzero(dist > min_factor * palm_radius)[0]
    return idx[np.argsort(-values[idx])][:n]


def label_fingertips(positions: np.ndarray, centre: np.ndarray, handedness: str) -> np.ndarray:
    """The five candidate positions (5, 2) reordered thumb … pinkie."""
    return np.asarray(positions)[sweep_order(positions, centre, handedness)]
