"""Initial fingertip labelling on the open hand (thesis §5.3.5, Initialization).

The hand is assumed open, palm towards the camera and upright. The palm is the thickest
part of the skin blob (the maximum of its distance transform); fingertip candidates are
maximum Hough bins well outside the palm. For a right hand the thumb is the right-most
candidate and the others follow by a counter-clockwise line sweep in polar coordinates
around the palm centre (as seen in the image, y up); for a left hand the thumb is the
left-most candidate and the sweep runs clockwise. Result order: thumb, index, middle,
ring, pinkie. We take the thumb and the sweep sense from the hand itself (see
:func:`sweep_order`), so the labelling also works on a hand seen from its back with the
fingers pointing down, where the index can lie further right than the thumb.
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
    """Indices of ``points`` (N, 2) in thumb-first line-sweep order around the palm ``centre``.

    Sorted by polar angle, the fingertips of an open hand leave their largest angular gap
    between the thumb and the pinkie, so the two ends of the sweep are the tips next to that
    gap. The thumb is the end further right for a right hand (left for a left hand), the
    thesis's "right-most bin" rule applied to the two candidates it can be, and the sweep
    runs from it across the other fingers: counter-clockwise (as seen in the image) for an
    upright right hand with its palm to the camera, as in the thesis, clockwise when the
    fingers point down, as for a right hand seen from its back reaching towards the camera.
    """
    if handedness not in ("right", "left"):
        raise ValueError(f"handedness must be 'right' or 'left', got {handedness!r}")
    points = np.asarray(points, np.float64)
    if len(points) < 2:
        return np.arange(len(points))
    angle = np.arctan2(-(points[:, 1] - centre[1]), points[:, 0] - centre[0])  # image y points down
    ccw = np.argsort(angle, kind="stable")
    gaps = np.mod(np.roll(angle[ccw], -1) - angle[ccw], 2 * np.pi)
    k = int(np.argmax(gaps))  # the gap lies between ccw[k] and ccw[k + 1]
    first, last = ccw[(k + 1) % len(ccw)], ccw[k]
    forward = np.roll(ccw, -(k + 1))  # from ``first`` counter-clockwise to ``last``
    first_is_thumb = points[first, 0] >= points[last, 0] if handedness == "right" else points[first, 0] <= points[last, 0]
    return forward if first_is_thumb else forward[::-1]


def border_runs(mask: np.ndarray) -> int:
    """How many separate stretches of the image border the (skin) ``mask`` touches."""
    m = mask > 0
    ring = np.concatenate([m[0, :], m[1:, -1], m[-1, -2::-1], m[-2:0:-1, 0]])
    if ring.all():
        return 1
    return int(np.count_nonzero(ring & ~np.roll(ring, 1)))


def whole_hand_in_view(mask: np.ndarray) -> bool:
    """The open hand of the initialisation is wholly in view: its blob meets the image border in at
    most one stretch (where the forearm leaves the image); a hand whose fingers are cut by the
    border meets it a second time."""
    return border_runs(mask) <= 1


def select_candidates(
    positions: np.ndarray,
    values: np.ndarray,
    centre: np.ndarray,
    palm_radius: float,
    dist: np.ndarray | None = None,
    n: int = 5,
    min_factor: float = 1.3,
    max_thickness: float = 0.45,
    tip_radius: float | None = None,
) -> np.ndarray:
    """Indices of the ``n`` strongest peaks that can be fingertips.

    A fingertip lies farther than ``min_factor`` palm radii from the palm centre and, with
    the distance transform ``dist`` of the skin blob, on a part thinner than
    ``max_thickness`` palm radii (a finger, not the forearm: about 0.23 against 0.65). With
    ``tip_radius`` it must also end its finger: two radii further out, away from the palm
    centre, there is no skin (a peak at a knuckle, where a finger meets the palm, has its
    finger there), and the peaks are taken strongest first, at least two radii apart (one arc can
    leave two peaks, as the thumb's does where it lies folded over the index).
    """
    d = np.hypot(positions[:, 0] - centre[0], positions[:, 1] - centre[1])
    ok = d > min_factor * palm_radius
    if dist is not None:
        ix = np.clip(np.rint(positions[:, 0]).astype(int), 0, dist.shape[1] - 1)
        iy = np.clip(np.rint(positions[:, 1]).astype(int), 0, dist.shape[0] - 1)
        thickness = dist[iy, ix]
        ok &= (thickness > 0.05 * palm_radius) & (thickness < max_thickness * palm_radius)
        if tip_radius is not None:
            outward = (positions - centre) / np.maximum(d, 1e-9)[:, None]
            beyond = positions + 2.0 * tip_radius * outward
            bx = np.rint(beyond[:, 0]).astype(int)
            by = np.rint(beyond[:, 1]).astype(int)
            inside = (bx >= 0) & (bx < dist.shape[1]) & (by >= 0) & (by < dist.shape[0])
            ok &= inside & (dist[np.clip(by, 0, dist.shape[0] - 1), np.clip(bx, 0, dist.shape[1] - 1)] == 0)
    idx = np.nonzero(ok)[0]
    idx = idx[np.argsort(-values[idx])]
    if tip_radius is None:
        return idx[:n]
    chosen: list[int] = []  # one peak per fingertip: a tip's arc can leave two peaks a radius or so apart
    for i in idx:
        if all(np.hypot(*(positions[i] - positions[j])) > 2.0 * tip_radius for j in chosen):
            chosen.append(int(i))
        if len(chosen) == n:
            break
    return np.array(chosen, dtype=int)


def label_fingertips(positions: np.ndarray, centre: np.ndarray, handedness: str) -> np.ndarray:
    """The five candidate positions (5, 2) reordered thumb … pinkie."""
    return np.asarray(positions)[sweep_order(positions, centre, handedness)]
