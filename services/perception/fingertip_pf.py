"""Vectorised particle filter over the five fingertips of one view (thesis §5.3.2, §5.3.5).

A state s is the N = 5 fingertip positions (x, y) in the image. Each step resamples the
particles, moves them by the predicted displacement v̂ plus Gaussian noise Ψ (Eq 5.2) and
weights them by two cues on the Hough observations Z_t:

* contour cue (Eq 5.12): the particle's contour C (its fingertips joined in finger order)
  against the edge image Z^E that joins the maximum bins Z^V; E_img is the mean distance
  from C to Z^E (a chamfer distance read from Z^E's distance transform),
  w_c = exp(−E_img / σ_c²);
* distance cue (Eq 5.13): w_d = exp(−Σ_j min_k ‖s(j) − Z^V_k‖ / (N σ_d²));

fused as w ∝ √(w_c w_d) (Eq 5.14). The estimate is the weighted mean (Eq 5.1).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

N_FINGERS = 5
CONTOUR_SAMPLES = 8
"""Points sampled on each of the N − 1 contour segments."""


def contour_distance_map(bins: np.ndarray, order: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Distance transform (float32, px) of Z^E: lines drawn between the maximum bins in ``order``."""
    lines = np.full(shape, 255, np.uint8)
    if len(bins) == 1:
        x, y = np.rint(bins[0]).astype(int)
        cv2.circle(lines, (int(x), int(y)), 0, 0, -1)
    pts = np.rint(np.asarray(bins)[order]).astype(np.int32)
    if len(pts) >= 2:
        cv2.polylines(lines, [pts.reshape(-1, 1, 2)], False, 0, 1)
    if len(bins) == 0:
        return np.full(shape, float(max(shape)), np.float32)
    return cv2.distanceTransform(lines, cv2.DIST_L2, 3)


@dataclass
class FingertipParticleFilter:
    """M particles (M, N, 2) with weights (M,); ``sigma_c`` and ``sigma_d`` are the cue widths (px^½)."""

    n_particles: int = 600
    sigma_c: float = 1.0
    sigma_d: float = 1.0
    finger_noise_px: float = 2.0
    hand_noise_px: float = 6.0
    seed: int = 0

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self.particles = np.zeros((self.n_particles, N_FINGERS, 2))
        self.weights = np.full(self.n_particles, 1.0 / self.n_particles)

    def initialise(self, tips: np.ndarray, spread_px: float = 1.0) -> None:
        """Equally weighted particles around the fingertips (N, 2)."""
        noise = self.rng.normal(0.0, spread_px, self.particles.shape)
        self.particles = np.asarray(tips, np.float64)[None] + noise
        self.weights = np.full(self.n_particles, 1.0 / self.n_particles)

    def resample(self) -> None:
        """Systematic resampling by weight."""
        positions = (self.rng.random() + np.arange(self.n_particles)) / self.n_particles
        idx = np.searchsorted(np.cumsum(self.weights), positions)
        self.particles = self.particles[np.minimum(idx, self.n_particles - 1)]

    def predict(self, displacement: np.ndarray, scale: float = 1.0) -> None:
        """s_t = s_{t−1} + v̂_t + Ψ (Eq 5.2): per-finger noise plus a hand-wide shift, scaled by ``scale``."""
        m = self.n_particles
        noise = self.rng.normal(0.0, self.finger_noise_px * scale, (m, N_FINGERS, 2))
        noise += self.rng.normal(0.0, self.hand_noise_px * scale, (m, 1, 2))
        self.particles = self.particles + np.asarray(displacement)[None] + noise

    def weigh(self, bins: np.ndarray, distance_map: np.ndarray) -> np.ndarray:
        """Weights by Eq 5.12–5.14 for maximum bins Z^V (K, 2) and Z^E's distance map."""
        p = self.particles
        h, w = distance_map.shape
        t = (np.arange(CONTOUR_SAMPLES) + 0.5) / CONTOUR_SAMPLES
        x, y = p[..., 0], p[..., 1]
        sx = x[:, :-1, None] + (x[:, 1:, None] - x[:, :-1, None]) * t  # samples on the contour, (M, N−1, S)
        sy = y[:, :-1, None] + (y[:, 1:, None] - y[:, :-1, None]) * t
        ix = np.clip(np.rint(sx), 0, w - 1).astype(np.intp).reshape(len(p), -1)
        iy = np.clip(np.rint(sy), 0, h - 1).astype(np.intp).reshape(len(p), -1)
        e_img = distance_map.ravel()[iy * w + ix].mean(axis=1)
        log_wc = -e_img / self.sigma_c**2  # Eq 5.12
        if len(bins):
            q = np.asarray(bins, np.float64)
            flat = p.reshape(-1, 2)
            squared = (flat * flat).sum(axis=1)[:, None] - 2.0 * flat @ q.T + (q * q).sum(axis=1)[None]
            d = np.sqrt(np.maximum(squared.min(axis=1), 0.0)).reshape(len(p), N_FINGERS)
            log_wd = -d.sum(axis=1) / (N_FINGERS * self.sigma_d**2)  # Eq 5.13
        else:
            log_wd = np.zeros(len(p))
        log_w = 0.5 * (log_wc + log_wd)  # √(w_c w_d), Eq 5.14
        w = np.exp(log_w - log_w.max())
        self.weights = w / w.sum()
        return self.weights

    def estimate(self) -> np.ndarray:
        """Σ w_i s_i (Eq 5.1), (N, 2)."""
        return np.tensordot(self.weights, self.particles, axes=1)

    def shift(self, correction: np.ndarray) -> None:
        """Move every particle by the per-finger ``correction`` (N, 2) (after mean shift)."""
        self.particles = self.particles + np.asarray(correction)[None]
