"""Multi-scale edges with local scale control (thesis §5.3.5, Eq 5.7–5.9; Elder & Zucker 1996).

The gradient is measured with steerable Gaussian-derivative basis filters (Eq 5.7) at the
scales σ_k = 0.5, 1, 2, 4 px. At each pixel the *minimum reliable scale* is used: the
smallest σ_k whose response magnitude (Eq 5.8) exceeds the noise threshold c_k of Eq 5.9,

    c_k = s_l √(−2 ln(1 − (1 − α)^(1/R))) / (2 √(2π) σ_k²),

where R is the number of pixels, α the significance level and s_l the *local* noise
level. As in the thesis, s_l is estimated per pixel within a 2σ_max × 2σ_max window: the
local standard deviation of the image's fine-scale residual (image minus its σ = 1
blur), which measures sensor noise in flat regions and grows near strong structure, so
that weak edges survive in quiet areas and noise next to strong edges is suppressed.
Rendered images carry no sensor noise, so ``noise_floor`` keeps s_l from collapsing to
zero. Edges are the reliable gradients that are maxima along the gradient direction at
their own minimum reliable scale (non-maximum suppression per scale).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numba
import numpy as np

SCALES = (0.5, 1.0, 2.0, 4.0)
"""σ_k in pixels, finest first (thesis §8.2: 4, 2, 1, 0.5)."""


@dataclass(frozen=True)
class EdgeMap:
    """Per-pixel edge result: ``edges`` (bool), gradient ``theta`` (rad, towards brighter),
    scale-normalised magnitude ``strength`` (≈ step height in grey levels) and ``scale`` (σ used, 0 = none)."""

    edges: np.ndarray
    theta: np.ndarray
    strength: np.ndarray
    scale: np.ndarray

    def points(self) -> tuple[np.ndarray, np.ndarray]:
        """Edge pixel coordinates (N, 2) as (x, y) and their gradient directions (N,)."""
        ys, xs = np.nonzero(self.edges)
        return np.column_stack([xs, ys]).astype(np.float32), self.theta[ys, xs]


def basis_kernels(sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """1-D factors of Eq 5.7: G^x_k(x, y) = d(x) g(y) with d(x) = −x/(√(2π)σ³) e^{−x²/2σ²}, g the 1-D Gaussian.

    ``d`` is returned reversed, because OpenCV filters by correlation and we want the convolution.
    """
    half = max(2, int(math.ceil(3.5 * sigma)))
    x = np.arange(-half, half + 1, dtype=np.float64)
    g = np.exp(-(x**2) / (2 * sigma**2)) / (math.sqrt(2 * math.pi) * sigma)
    d = -x / sigma**2 * g
    # normalise the sampled kernels: g sums to 1, d measures a unit ramp as 1
    g /= g.sum()
    d /= -(x * d).sum()
    return d[::-1].astype(np.float32).copy(), g.astype(np.float32)


def gradient(gray: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Responses r^x_k, r^y_k of the basis filters (Eq 5.7) at scale ``sigma`` (float32 images)."""
    d, g = basis_kernels(sigma)
    rx = cv2.sepFilter2D(gray, cv2.CV_32F, d, g, borderType=cv2.BORDER_REPLICATE)
    ry = cv2.sepFilter2D(gray, cv2.CV_32F, g, d, borderType=cv2.BORDER_REPLICATE)
    return rx, ry


def noise_threshold_factor(sigma: float, n_pixels: int, alpha: float) -> float:
    """c_k / s_l of Eq 5.9 for an image of ``n_pixels`` pixels."""
    alpha_p = 1.0 - (1.0 - alpha) ** (1.0 / max(n_pixels, 1))
    return math.sqrt(-2.0 * math.log(alpha_p)) / (2.0 * math.sqrt(2.0 * math.pi) * sigma**2)


def local_noise(gray: np.ndarray, window: int, noise_floor: float) -> np.ndarray:
    """s_l: standard deviation of the fine-scale residual within a ``window`` × ``window`` neighbourhood."""
    residual = gray - cv2.GaussianBlur(gray, (0, 0), 1.0, borderType=cv2.BORDER_REPLICATE)
    var = cv2.blur(residual * residual, (window, window), borderType=cv2.BORDER_REPLICATE)
    return np.maximum(np.sqrt(np.maximum(var, 0.0)), noise_floor)


@numba.njit(cache=True)
def _select_scale(rx, ry, magnitude, threshold, sigma, min_step, undecided, theta, strength, scale, edges):  # pragma: no cover - compiled
    """One scale of the local scale control, in place: the undecided pixels whose response is
    reliable (``magnitude`` above ``threshold``, Eq 5.9) take this scale's direction, strength
    and σ, and become edges where their step is at least ``min_step`` and ``magnitude`` is a
    maximum along the gradient direction (quantised to 0°, 45°, 90°, 135°)."""
    h, w = magnitude.shape
    step_factor = np.float32(math.sqrt(2 * math.pi) * sigma)  # a step of height h gives h / (√(2π) σ)
    eighth = np.pi / 8
    for y in range(h):
        for x in range(w):
            m = magnitude[y, x]
            if not undecided[y, x] or not m > threshold[y, x]:
                continue
            undecided[y, x] = False
            direction = np.arctan2(ry[y, x], rx[y, x])
            theta[y, x] = direction
            step = m * step_factor
            strength[y, x] = step
            scale[y, x] = sigma
            if step < min_step:
                continue
            angle = direction % np.pi
            sector = int(np.floor((angle + eighth) / (np.pi / 4))) % 4
            dx = 1 if sector < 2 else (0 if sector == 2 else -1)
            dy = 0 if sector == 0 else 1
            ahead = magnitude[min(max(y + dy, 0), h - 1), min(max(x + dx, 0), w - 1)]
            behind = magnitude[min(max(y - dy, 0), h - 1), min(max(x - dx, 0), w - 1)]
            if m >= ahead and m > behind:
                edges[y, x] = True


def multiscale_edges(
    gray: np.ndarray,
    scales: tuple[float, ...] = SCALES,
    alpha: float = 0.5,
    noise_floor: float = 1.0,
    min_step: float = 8.0,
    n_pixels: int | None = None,
    mask: np.ndarray | None = None,
) -> EdgeMap:
    """Edges of a grey image (0..255) by local scale control (Eq 5.7–5.9) and non-maximum suppression.

    ``n_pixels`` is R of Eq 5.9 (default: the image size, which for a region of interest
    should be the full frame's), ``min_step`` a floor on the edge contrast in grey levels;
    with a ``mask`` (bool, the image's shape) only its pixels are examined: the others are no edge.
    """
    gray = np.asarray(gray, np.float32)
    n_pixels = n_pixels or gray.size
    window = max(3, int(round(2 * max(scales))))
    s_l = local_noise(gray, window, noise_floor)
    h, w = gray.shape
    theta = np.zeros((h, w), np.float32)
    strength = np.zeros((h, w), np.float32)
    scale = np.zeros((h, w), np.float32)
    undecided = np.ones((h, w), bool) if mask is None else np.asarray(mask, bool).copy()
    edges = np.zeros((h, w), bool)
    for sigma in scales:
        rx, ry = gradient(gray, sigma)
        magnitude = cv2.magnitude(rx, ry)
        threshold = noise_threshold_factor(sigma, n_pixels, alpha) * s_l
        _select_scale(rx, ry, magnitude, threshold, sigma, min_step, undecided, theta, strength, scale, edges)
    return EdgeMap(edges=edges, theta=theta, strength=strength, scale=scale)
