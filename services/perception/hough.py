"""Circle Hough transform from edge direction (thesis §5.3.5, Eq 5.10–5.11).

Each edge pixel (x, y) with gradient direction θ votes once per radius r_m of the set
R_n = {m_0 r, …, m_n r} at the two points (u, v) = (x ± r_m cos θ, y ± r_m sin θ) of
Eq 5.11; the accumulator I_H is then smoothed with the Gaussian G(r/2) into the density on
which the particle filter and mean shift work. A vote may be restricted to centres that
lie in the (skin) foreground, which removes the outward votes of a convex fingertip, and
the ridge that a finger's parallel sides vote along its axis can be suppressed.
"""

from __future__ import annotations

import cv2
import numpy as np

RADIUS_FACTORS = (0.7, 0.85, 1.0, 1.15, 1.3)
"""m_0 … m_n of the radius set R_n (0 < m_0 < m_n < 2)."""
ANISOTROPY_WEIGHT = 0.5
"""How much of the one-directional (finger-side) vote mass is removed, 0..1."""


def hough_accumulator(
    points: np.ndarray,
    theta: np.ndarray,
    radius: float,
    shape: tuple[int, int],
    factors: tuple[float, ...] = RADIUS_FACTORS,
    foreground: np.ndarray | None = None,
    smooth: bool = True,
    anisotropy_weight: float = ANISOTROPY_WEIGHT,
) -> np.ndarray:
    """The (smoothed) Hough space I_H (float32, ``shape``) for edge ``points`` (N, 2) as (x, y).

    With ``anisotropy_weight`` k > 0 the density is N − k |Σ e^{2iφ}|, φ the direction from
    which each vote came: votes from a circular arc come from all around (their doubled
    angles cancel), while the two parallel sides of a finger vote from two opposite
    directions only and build a ridge along the finger axis, which this removes.
    """
    h, w = shape
    if len(points) == 0:
        return np.zeros(shape, np.float32)
    radii = radius * np.asarray(factors, np.float32)
    direction = np.column_stack([np.cos(theta), np.sin(theta)]).astype(np.float32)
    offsets = (radii[:, None, None] * direction[None]).reshape(-1, 2)  # (R·N, 2)
    base = np.tile(points, (len(radii), 1))
    centres = np.concatenate([base + offsets, base - offsets])
    doubled = np.tile(2.0 * np.asarray(theta, np.float32), 2 * len(radii))
    u = np.rint(centres[:, 0]).astype(np.int64)
    v = np.rint(centres[:, 1]).astype(np.int64)
    keep = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    if foreground is not None:
        keep[keep] = foreground[v[keep], u[keep]] > 0
    index = v[keep] * w + u[keep]
    votes = np.bincount(index, minlength=h * w).astype(np.float32).reshape(h, w)
    sigma = max(radius / 2.0, 0.5)
    if smooth:
        votes = cv2.GaussianBlur(votes, (0, 0), sigma, borderType=cv2.BORDER_CONSTANT)
    if anisotropy_weight <= 0:
        return votes
    fields = []
    for component in (np.cos(doubled[keep]), np.sin(doubled[keep])):
        f = np.bincount(index, weights=component, minlength=h * w).astype(np.float32).reshape(h, w)
        fields.append(cv2.GaussianBlur(f, (0, 0), sigma, borderType=cv2.BORDER_CONSTANT) if smooth else f)
    return np.maximum(votes - anisotropy_weight * cv2.magnitude(fields[0], fields[1]), 0.0)


def peaks(density: np.ndarray, min_distance: float, threshold: float = 0.0, max_peaks: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """Local maxima (maximum bins) of ``density``: positions (K, 2) as (x, y) and values (K,), strongest first.

    Peaks closer than ``min_distance`` to a stronger one are suppressed.
    """
    size = max(3, int(2 * round(min_distance / 2) + 1))
    dilated = cv2.dilate(density, cv2.getStructuringElement(cv2.MORPH_RECT, (size, size)))
    ys, xs = np.nonzero((density >= dilated) & (density > threshold))
    values = density[ys, xs]
    order = np.argsort(-values)
    chosen: list[int] = []
    for i in order:
        if all((xs[i] - xs[j]) ** 2 + (ys[i] - ys[j]) ** 2 >= min_distance**2 for j in chosen):
            chosen.append(i)
            if len(chosen) == max_peaks:
                break
    idx = np.asarray(chosen, int)
    return np.column_stack([xs[idx], ys[idx]]).astype(np.float64), values[idx].astype(np.float64)


def voter_radius(
    centres: np.ndarray,
    points: np.ndarray,
    theta: np.ndarray,
    radius: np.ndarray,
    factors: tuple[float, ...] = RADIUS_FACTORS,
    angle_tol: float = 0.35,
) -> tuple[np.ndarray, np.ndarray]:
    """Radius (K,) px of each circle from the edge pixels voting for its centre, and their count (K,).

    A voter lies within the radius set's range [m_0 r, m_n r] of the centre and its edge
    normal points at the centre within ``angle_tol`` rad. The radius is the voters'
    median distance; with fewer than 5 voters the given radius is kept.
    """
    centres = np.asarray(centres, np.float64)
    radius = np.broadcast_to(np.asarray(radius, np.float64), (len(centres),))
    out = radius.copy()
    counts = np.zeros(len(centres), int)
    if len(points) == 0:
        return out, counts
    normal = np.column_stack([np.cos(theta), np.sin(theta)])
    for k, (c, r) in enumerate(zip(centres, radius)):
        d = points - c
        dist = np.linalg.norm(d, axis=1)
        near = (dist >= factors[0] * r) & (dist <= factors[-1] * r)
        if not near.any():
            continue
        cos = np.abs((d[near] * normal[near]).sum(1)) / np.maximum(dist[near], 1e-9)
        voters = dist[near][cos >= np.cos(angle_tol)]
        counts[k] = len(voters)
        if len(voters) >= 5:
            out[k] = float(np.median(voters))
    return out, counts
