"""Hand tracking in the wide views (thesis §5.3.4): skin blob, ellipse shape cue, particle filter.

Per view the observation is the skin blob's palm: the palm centre is the maximum of the
blob's distance transform (the thickest part, which excludes the thinner forearm and
fingers) and the hand ellipse e_I = (θ_I, r_I) comes from the second moments of the blob
pixels within a few palm radii of it. A particle s = (x, y, θ, r) is weighted by the
distance cue (Eq 5.4 with B = 1) and the shape cue of Eq 5.6,
d_s = ½(|θ_i − θ_I|/π + |r_i − r_I|), fused as in Eq 5.5 (√(w_s w_d), normalised). The
two views' estimates are triangulated into the 3-D hand position.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from services.perception.skin import SkinModel, blobs, skin_mask


@dataclass(frozen=True)
class HandObservation:
    """Palm centre (x, y) px, palm radius px, ellipse (cx, cy, semi-major, semi-minor, angle rad)
    and the skin blobs it was found among (uint8 mask, 1 = skin), for stereo matching."""

    centre: np.ndarray
    palm_radius: float
    ellipse: np.ndarray
    skin: np.ndarray

    @property
    def ratio(self) -> float:
        """r_I: minor over major axis."""
        return float(self.ellipse[3] / max(self.ellipse[2], 1e-9))


def observe_hand(rgb: np.ndarray, skin: SkinModel = SkinModel(), min_area: float = 150.0, reach: float = 2.5,
                 near: np.ndarray | None = None, gate_px: float = 80.0) -> HandObservation | None:
    """The hand in one view, or None when there is no skin blob of ``min_area`` px.

    The palm is the maximum of the skin's distance transform, taken with the image border as
    background (a forearm cut by the border is not thicker there) and, given the filter's
    prediction ``near``, within ``gate_px`` of it (seen from the side the forearm is as thick as
    the palm, and its distance ridge runs to the border otherwise).
    """
    mask = skin_mask(rgb, skin)
    found = blobs(mask, min_area=min_area, max_blobs=4)
    if not found:
        return None
    skin_px = np.zeros(mask.shape, np.uint8)
    for b in found:
        skin_px[b.mask] = 1
    dist = cv2.distanceTransform(cv2.copyMakeBorder(skin_px, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0), cv2.DIST_L2, 5)[1:-1, 1:-1]
    if near is not None:
        h, w = dist.shape
        yy, xx = np.ogrid[:h, :w]
        gated = np.where((xx - near[0]) ** 2 + (yy - near[1]) ** 2 <= gate_px**2, dist, 0)
        if gated.max() > 0:
            dist = gated
    _, palm_r, _, loc = cv2.minMaxLoc(dist)
    blob = next(b for b in found if b.mask[loc[1], loc[0]]).mask
    # sub-pixel palm centre: centroid of the distance-transform plateau near its maximum
    ys, xs = np.nonzero(dist >= 0.9 * palm_r)
    near_max = np.hypot(xs - loc[0], ys - loc[1]) < 0.5 * palm_r + 1
    centre = np.array([xs[near_max].mean(), ys[near_max].mean()])
    ys, xs = np.nonzero(blob)
    keep = np.hypot(xs - centre[0], ys - centre[1]) <= reach * palm_r
    ellipse = moment_ellipse(xs[keep], ys[keep])
    return HandObservation(centre, float(palm_r), ellipse, skin_px)


def moment_ellipse(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """(cx, cy, semi-major, semi-minor, angle) of the region's second moments (angle of the major axis, rad)."""
    cx, cy = float(xs.mean()), float(ys.mean())
    cov = np.cov(np.vstack([xs - cx, ys - cy])) if len(xs) > 2 else np.eye(2)
    values, vectors = np.linalg.eigh(cov)
    major = vectors[:, 1]
    return np.array([cx, cy, 2 * np.sqrt(max(values[1], 1e-9)), 2 * np.sqrt(max(values[0], 1e-9)),
                     float(np.arctan2(major[1], major[0]))])


def angle_difference(a: np.ndarray, b: float) -> np.ndarray:
    """|a − b| for ellipse orientations (period π), in [0, π/2]."""
    d = np.mod(np.asarray(a) - b + np.pi / 2, np.pi) - np.pi / 2
    return np.abs(d)


@dataclass
class HandParticleFilter:
    """Particles (M, 4) = (x, y, θ, r) for one view; widths of the cues in px and shape units."""

    n_particles: int = 300
    sigma_d_px: float = 4.0
    sigma_s: float = 0.05
    position_noise_px: float = 5.0
    angle_noise: float = 0.08
    ratio_noise: float = 0.03
    seed: int = 0

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self.particles = np.zeros((self.n_particles, 4))
        self.weights = np.full(self.n_particles, 1.0 / self.n_particles)
        self.velocity = np.zeros(2)
        self.initialised = False

    def initialise(self, obs: HandObservation) -> None:
        state = np.array([obs.centre[0], obs.centre[1], obs.ellipse[4], obs.ratio])
        self.particles = state[None] + self.rng.normal(0, 1, (self.n_particles, 4)) * [2.0, 2.0, 0.05, 0.02]
        self.weights[:] = 1.0 / self.n_particles
        self.velocity = np.zeros(2)
        self.initialised = True

    def step(self, obs: HandObservation | None) -> np.ndarray:
        """Resample, predict (constant velocity + noise, Eq 5.2), weigh by Eq 5.4–5.6; return the estimate."""
        if not self.initialised:
            if obs is None:
                raise ValueError("the hand filter needs an observation to start")
            self.initialise(obs)
            return self.estimate()
        previous = self.estimate()
        idx = np.minimum(np.searchsorted(np.cumsum(self.weights), (self.rng.random() + np.arange(self.n_particles)) / self.n_particles),
                         self.n_particles - 1)
        p = self.particles[idx]
        noise = self.rng.normal(0, 1, p.shape) * [self.position_noise_px, self.position_noise_px, self.angle_noise, self.ratio_noise]
        p = p + noise
        p[:, :2] += self.velocity
        p[:, 3] = np.clip(p[:, 3], 0.05, 1.0)
        if obs is not None:
            d2 = ((p[:, :2] - obs.centre) ** 2).sum(1)
            log_wd = -d2 / (2 * self.sigma_d_px**2)
            shape = 0.5 * (angle_difference(p[:, 2], obs.ellipse[4]) / np.pi + np.abs(p[:, 3] - obs.ratio))  # Eq 5.6
            log_ws = -shape / self.sigma_s
            log_w = 0.5 * (log_wd + log_ws)  # Eq 5.5
            w = np.exp(log_w - log_w.max())
            self.weights = w / w.sum()
        else:
            self.weights = np.full(self.n_particles, 1.0 / self.n_particles)
        self.particles = p
        estimate = self.estimate()
        self.velocity = 0.7 * (estimate[:2] - previous[:2]) if obs is not None else 0.5 * self.velocity
        return estimate

    def estimate(self) -> np.ndarray:
        """Weighted mean (Eq 5.1); the orientation averaged on the doubled-angle circle."""
        w = self.weights
        xy = w @ self.particles[:, :2]
        theta = 0.5 * np.arctan2(w @ np.sin(2 * self.particles[:, 2]), w @ np.cos(2 * self.particles[:, 2]))
        return np.array([xy[0], xy[1], theta, w @ self.particles[:, 3]])
