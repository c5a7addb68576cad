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
    than the fingertip peak would slide along the finger's Hough ridge.
    """
    h, w = density.shape
    centres = np.asarray(starts, np.float64).copy()
    lo, hi = (np.broadcast_to(np.asarray(b, np.float64), (len(centres),)) for b in sigma_bounds)
    sig = np.clip(np.asarray(sigmas, np.float64).copy(), lo, hi)
    half = int(np.ceil(2.5 * sig.max()))
    offsets = np.arange(-half, half + 1)
    oy, ox = np.meshgrid(offsets, offsets, indexing="ij")
    ox, oy = ox.ravel(), oy.ravel()
    iterations = 0
    for iterations in range(1, max_iterations + 1):
        cx = np.rint(centres[:, 0]).astype(int)[:, None] + ox[None]
        cy = np.rint(centres[:, 1]).astype(int)[:, None] + oy[None]
        valid = (cx >= 0) & (cx < w) & (cy >= 0) & (cy < h)
        values = np.where(valid, density[np.clip(cy, 0, h - 1), np.clip(cx, 0, w - 1)], 0.0)
        dx = cx - centres[:, :1]
        dy = cy - centres[:, 1:]
        kernel = np.exp(-(dx**2 + dy**2) / (2 * sig[:, None] ** 2))
        weights = kernel * values  # Eq 5.16 (unnormalised)
        total = weights.sum(axis=1)
        ok = total > 1e-12
        lam = np.where(ok[:, None], weights / np.where(ok, total, 1.0)[:, None], 0.0)
        new = np.column_stack([(lam * cx).sum(1), (lam * cy).sum(1)])  # Eq 5.17
        new[~ok] = centres[~ok]
        ex, ey = cx - new[:, :1], cy - new[:, 1:]
        cov_trace = (lam * (ex**2 + ey**2)).sum(1) / 2.0  # mean eigenvalue of Σ, Eq 5.18
        sig = np.where(ok, np.clip(np.sqrt(c * cov_trace), lo, hi), sig)
        shift = np.linalg.norm(new - centres, axis=1)
        centres = new
        if np.all(shift < tol_px):
            break
    ix = np.clip(np.rint(centres[:, 0]).astype(int), 0, w - 1)
    iy = np.clip(np.rint(centres[:, 1]).astype(int), 0, h - 1)
    return ModeEstimate(centres, sig, density[iy, ix].astype(np.float64), iterations)

