"""EM-like mean shift with scale adaptation on the Hough density (thesis Eq 5.15–5.18).

After Zivkovic & Kröse (2004): a Gaussian G(p̂, σ) is fitted to the local density I_H
around each fingertip. Per iteration the pixel weights λ_j ∝ G(p_j; p̂, σ) I_H(p_j)
(Eq 5.16) move the centre to Σ λ_j p_j (Eq 5.17) and re-estimate the spread
Σ = c Σ λ_j (p_j − p̂)(p_j − p̂)ᵀ (Eq 5.18); σ is the root of Σ's mean eigenvalue. Because I_H is smoothed with G(r/2), σ
tracks the assumed radius rather than the true one, so the radius itself is re-measured
from the edge pixels that vote for the converged centre (:func:`hough.voter_radius`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

SPREAD_FACTOR = 2.0
"""c of Eq 5.18: the product of the kernel and a Gaussian density of variance s² has
variance s²σ²/(s² + σ²), so c = 2 makes s = σ the fixed point for a Gaussian peak."""


@dataclass(frozen=True)
class ModeEstimate:
    """Converged centres (K, 2) px, spreads σ (K,) px, the density at each centre (K,) and iterations used."""

    centres: np.ndarray
    sigmas: np.ndarray
    density: np.ndarray
    iterations: int


def mean_shift(
    density: np.ndarray,
    starts: np.ndarray,
    sigmas: np.ndarray,
    max_iterations: int = 20,
    tol_px: float = 0.1,
    c: float = SPREAD_FACTOR,
    sigma_bounds: tuple[np.ndarray | float, np.ndarray | float] = (1.0, 40.0),
) -> ModeEstimate:
    """Run Eq 5.16–5.18 for every start point (K, 2) with initial spreads (K,), all at once.

    ``sigma_bounds`` (scalars or per start) bound the adapted spread: a kernel much wider
    than the fingertip peak would slide along the finger's Hough ridge. Each iteration weighs
    the pixels within 2.5 initial σ (the largest) of a centre; all centres move in the same
    iteration until every one has moved less than ``tol_px``.
    """
    h, w = density.shape
    centres = np.asarray(starts, np.float64).copy()
    lo, hi = (np.ascontiguousarray(np.broadcast_to(np.asarray(b, np.float64), (len(centres),))) for b in sigma_bounds)
    sig = np.clip(np.asarray(sigmas, np.float64).copy(), lo, hi)
    half = int(np.ceil(2.5 * sig.max())) if len(sig) else 0
    iterations = _iterate(np.ascontiguousarray(density, np.float64), centres, sig, lo, hi, half,
                          max_iterations, tol_px, c)
    ix = np.clip(np.rint(centres[:, 0]).astype(int), 0, w - 1)
    iy = np.clip(np.rint(centres[:, 1]).astype(int), 0, h - 1)
    return ModeEstimate(centres, sig, density[iy, ix].astype(np.float64), iterations)


@numba.njit(cache=True)
def _iterate(density, centres, sig, lo, hi, half, max_iterations, tol_px, c):  # pragma: no cover - compiled
    """Eq 5.16–5.18 in place on ``centres`` (K, 2) and ``sig`` (K,); returns the iterations used.

    The Gaussian of Eq 5.16 is separable, so the weights are summed per column and per row
    of the (2·half+1)² window around each centre's pixel; pixels outside the image weigh nothing."""
    h, w = density.shape
    k_count = centres.shape[0]
    n = 2 * half + 1
    kx = np.empty(n)
    ky = np.empty(n)
    col = np.empty(n)
    row = np.empty(n)
    new = np.empty((k_count, 2))
    iterations = 0
    for it in range(1, max_iterations + 1):
        iterations = it
        largest_shift = 0.0
        for k in range(k_count):
            px = int(np.rint(centres[k, 0]))
            py = int(np.rint(centres[k, 1]))
            inv = 1.0 / (2.0 * sig[k] * sig[k])
            for j in range(n):
                dx = px - half + j - centres[k, 0]
                dy = py - half + j - centres[k, 1]
                kx[j] = np.exp(-dx * dx * inv)
                ky[j] = np.exp(-dy * dy * inv)
                col[j] = 0.0
                row[j] = 0.0
            for jy in range(n):
                y = py - half + jy
                if y < 0 or y >= h:
                    continue
                for jx in range(n):
                    x = px - half + jx
                    if x < 0 or x >= w:
                        continue
                    v = density[y, x] * ky[jy] * kx[jx]  # Eq 5.16 (unnormalised)
                    col[jx] += v
                    row[jy] += v
            total = 0.0
            mx = 0.0
            my = 0.0
            for j in range(n):
                total += col[j]
                mx += col[j] * (px - half + j)
                my += row[j] * (py - half + j)
            if total <= 1e-12:
                new[k, 0] = centres[k, 0]
                new[k, 1] = centres[k, 1]
                continue
            mx /= total  # Eq 5.17
            my /= total
            spread = 0.0
            for j in range(n):
                ex = px - half + j - mx
                ey = py - half + j - my
                spread += col[j] * ex * ex + row[j] * ey * ey
            s = np.sqrt(c * spread / total / 2.0)  # σ² = c · mean eigenvalue of Σ, Eq 5.18
            sig[k] = min(max(s, lo[k]), hi[k])
            new[k, 0] = mx
            new[k, 1] = my
        for k in range(k_count):
            shift = np.hypot(new[k, 0] - centres[k, 0], new[k, 1] - centres[k, 1])
            largest_shift = max(largest_shift, shift)
            centres[k, 0] = new[k, 0]
            centres[k, 1] = new[k, 1]
        if largest_shift < tol_px:
            break
    return iterations
