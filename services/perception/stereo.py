"""Stereo geometry in the robot base frame: projection, epipolar matching and triangulation.

Every camera comes with K and T_base_cam (camera → base, OpenCV axes) from the frame it
belongs to, so all results are in the base frame. Two-view points are triangulated with
``cv2.triangulatePoints`` (linear DLT); points seen by more views use the same DLT over
all of them.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment


def projection_matrix(K: np.ndarray, T_base_cam: np.ndarray) -> np.ndarray:
    """P = K [Rᵀ | −Rᵀ t] (3×4): base-frame points to pixels."""
    R, t = T_base_cam[:3, :3], T_base_cam[:3, 3]
    return K @ np.hstack([R.T, (-R.T @ t)[:, None]])


def project(points: np.ndarray, K: np.ndarray, T_base_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (N, 2) and depths (N,) of base-frame points (N, 3)."""
    cam = (np.asarray(points, float) - T_base_cam[:3, 3]) @ T_base_cam[:3, :3]
    depth = cam[:, 2]
    safe = np.where(np.abs(depth) > 1e-9, depth, np.nan)
    uv = (cam[:, :2] / safe[:, None]) @ K[:2, :2].T + K[:2, 2]
    return uv, depth


def triangulate(uv_a: np.ndarray, uv_b: np.ndarray, P_a: np.ndarray, P_b: np.ndarray) -> np.ndarray:
    """Base-frame points (N, 3) from matched pixels (N, 2) in two views."""
    uv_a = np.asarray(uv_a, np.float64).reshape(-1, 2)
    uv_b = np.asarray(uv_b, np.float64).reshape(-1, 2)
    if len(uv_a) == 0:
        return np.zeros((0, 3))
    X = cv2.triangulatePoints(P_a, P_b, uv_a.T.copy(), uv_b.T.copy())
    return (X[:3] / X[3]).T


def triangulate_views(uvs: list[np.ndarray], projections: list[np.ndarray]) -> np.ndarray:
    """One base-frame point (3,) from its pixels in two or more views (linear DLT, SVD)."""
    if len(uvs) < 2:
        raise ValueError("a point needs at least two views")
    rows = []
    for (u, v), P in zip(uvs, projections):
        rows.append(u * P[2] - P[0])
        rows.append(v * P[2] - P[1])
    A = np.asarray(rows)
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    X = np.linalg.svd(A)[2][-1]
    return X[:3] / X[3]


def fundamental_matrix(K_a: np.ndarray, T_a: np.ndarray, K_b: np.ndarray, T_b: np.ndarray) -> np.ndarray:
    """F with x_bᵀ F x_a = 0 for pixels of one base-frame point in views a and b."""
    T_ba = np.linalg.inv(T_b) @ T_a  # camera a → camera b
    R, t = T_ba[:3, :3], T_ba[:3, 3]
    tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    return np.linalg.inv(K_b).T @ tx @ R @ np.linalg.inv(K_a)


def epipolar_distance(uv_a: np.ndarray, uv_b: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Distance (px) of each point of view b (…, 2) from the epipolar line of its partner in view a."""
    ha = np.concatenate([uv_a, np.ones(uv_a.shape[:-1] + (1,))], axis=-1)
    hb = np.concatenate([uv_b, np.ones(uv_b.shape[:-1] + (1,))], axis=-1)
    lines = ha @ F.T
    return np.abs((lines * hb).sum(-1)) / np.maximum(np.linalg.norm(lines[..., :2], axis=-1), 1e-12)


def match_epipolar(uv_a: np.ndarray, uv_b: np.ndarray, F: np.ndarray, max_distance_px: float) -> list[tuple[int, int]]:
    """Pairs (i, j) of points in views a and b that best satisfy the epipolar constraint (Hungarian)."""
    if len(uv_a) == 0 or len(uv_b) == 0:
        return []
    cost = epipolar_distance(np.asarray(uv_a)[:, None, :], np.asarray(uv_b)[None, :, :], F)
    rows, cols = linear_sum_assignment(np.where(cost <= max_distance_px, cost, 1e6))
    return [(int(i), int(j)) for i, j in zip(rows, cols) if cost[i, j] <= max_distance_px]


def reprojection_error(point: np.ndarray, uvs: list[np.ndarray], Ks: list[np.ndarray], Ts: list[np.ndarray]) -> float:
    """Largest pixel distance between ``point`` reprojected and its observations."""
    errors = [np.linalg.norm(project(point[None], K, T)[0][0] - uv) for uv, K, T in zip(uvs, Ks, Ts)]
    return float(max(errors))


SILHOUETTE_BLUR_SIGMA_PX = 1.0
"""The silhouettes are blurred lightly before the least squares, so a sub-pixel shift of an outline
changes the mismatch smoothly."""
SILHOUETTE_BLUR_RADIUS_PX = 4
"""Half the Gaussian kernel (4 σ, OpenCV's own choice for float images): a crop blurred with this
margin holds the values of the whole blurred mask, inside the margin."""


def _blurred_crop(mask: np.ndarray, centres: np.ndarray, half_window_px: int) -> tuple[np.ndarray, np.ndarray]:
    """The lightly blurred float mask over the part of the image that windows of ``half_window_px``
    around ``centres`` (N, 2, float32) read (plus one pixel for the interpolation and the blur's
    margin), and its origin (x, y) in the image: blurring only that crop gives the windows the
    values of the whole blurred mask, since a crop edge is either the image's edge or a margin away."""
    h, w = mask.shape[:2]
    reach = half_window_px + 2 + SILHOUETTE_BLUR_RADIUS_PX
    lo = np.floor(centres.min(axis=0)) - reach
    hi = np.ceil(centres.max(axis=0)) + reach + 1
    x0, y0 = (int(np.clip(v, 0, n - 1)) for v, n in zip(lo, (w, h)))
    x1, y1 = (int(np.clip(v, m + 1, n)) for v, m, n in zip(hi, (x0, y0), (w, h)))
    crop = np.asarray(mask[y0:y1, x0:x1], np.float32)
    kernel = 2 * SILHOUETTE_BLUR_RADIUS_PX + 1
    return cv2.GaussianBlur(crop, (kernel, kernel), SILHOUETTE_BLUR_SIGMA_PX), np.array([x0, y0], np.float32)


def silhouette_depth(
    mask_a: np.ndarray,
    mask_b: np.ndarray,
    uv_a: np.ndarray,
    K_a: np.ndarray,
    T_a: np.ndarray,
    K_b: np.ndarray,
    T_b: np.ndarray,
    depth_range_m: tuple[float, float],
    half_window_px: int,
    step_m: float = 0.0025,
) -> tuple[float, float] | None:
    """Depth (m, along camera a's optical axis) of the pixel ``uv_a`` of view a at which a window
    of view a's silhouette ``mask_a`` best matches view b's ``mask_b`` around the point's
    projection (least squares on the lightly blurred masks, sub-sample by a parabola), searched
    over ``depth_range_m`` (near, far) in steps of ``step_m``, and the mean squared mismatch
    there; None when the best match is at the end of the search or the window holds no
    silhouette edge.

    The whole outline in the window fixes the disparity, not one pixel per view: two blob
    centres found independently in each view (distance-transform maxima) disagree by a pixel
    or two, which at the wide cameras' 9 cm baseline is 20–40 mm of depth at 1 m.
    """
    size = (2 * half_window_px + 1, 2 * half_window_px + 1)
    centre = np.array([uv_a[0], uv_a[1]], np.float32)
    a, origin_a = _blurred_crop(mask_a, centre[None], half_window_px)
    patch_a = cv2.getRectSubPix(a, size, tuple(float(c) for c in centre - origin_a))
    if patch_a.min() > 0.5 or patch_a.max() < 0.5:
        return None
    near, far = depth_range_m
    candidates = max(3, int(np.ceil((far - near) / step_m)) + 1)
    z = np.linspace(near, far, candidates)
    ray = np.linalg.inv(K_a) @ np.array([uv_a[0], uv_a[1], 1.0])
    points = T_a[:3, 3] + np.outer(z, T_a[:3, :3] @ ray)
    uv_b, depth_b = project(points, K_b, T_b)
    valid = (depth_b > 0) & np.isfinite(uv_b).all(axis=1)
    cost = np.full(candidates, np.inf)
    if valid.any():
        centres_b = uv_b[valid].astype(np.float32)
        b, origin_b = _blurred_crop(mask_b, centres_b, half_window_px)
        for k, c in zip(np.flatnonzero(valid), centres_b - origin_b):
            cost[k] = float(np.mean((cv2.getRectSubPix(b, size, (float(c[0]), float(c[1]))) - patch_a) ** 2))
    best = int(np.argmin(cost))
    if best == 0 or best == candidates - 1 or not np.isfinite(cost[best - 1:best + 2]).all():
        return None
    left, mid, right = cost[best - 1:best + 2]
    curvature = left - 2 * mid + right
    offset = 0.5 * (left - right) / curvature if curvature > 0 else 0.0
    return float(z[best] + offset * (z[1] - z[0])), float(mid)

