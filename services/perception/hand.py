"""Hand tracking in the wide views (thesis §5.3.4): skin blob, ellipse shape cue, particle filter.

Per view the observation is the skin blob's palm: the palm centre comes from the blob's
distance transform (:func:`palm_centre`: the thickest part, which excludes the thinner forearm
and spread fingers, taken at its forearm end where fused or curled fingers prolong it) and the
hand ellipse e_I = (θ_I, r_I) comes from the second moments of the blob pixels within a few palm
radii of it. A particle s = (x, y, θ, r) is weighted by the
distance cue (Eq 5.4 with B = 1) and the shape cue of Eq 5.6,
d_s = ½(|θ_i − θ_I|/π + |r_i − r_I|), fused as in Eq 5.5 (√(w_s w_d), normalised). The
two views' estimates are triangulated into the 3-D hand position.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from grasp.humanhand import FOREARM_RADIUS, PALM_HALF_WIDTH
from services.perception.skin import SkinModel, blobs, skin_mask

PALM_PLATEAU = 0.95
"""Distance-transform values of at least this fraction of the maximum are the palm's plateau: the
centres of the discs nearly as large as the largest one inscribed in the blob."""
FOREARM_RING = (3.0, 6.0)
"""Blob pixels this many palm radii from the largest inscribed disc are forearm: the fingertips
reach about 2.4 palm radii from the palm centre (palm centre to middle fingertip 0.104 m against
the palm's half width 0.043 m), the forearm 0.26 m."""
FOREARM_CORE = 0.5
"""Of the pixels in the ring, those farther than this (palm radii) from the background are the
forearm's core (its radius 0.65 of the palm's half width): a finger's radius is 0.23, two fused
fingers' 0.46, so a stretched hand's fingertips reaching into the ring do not count as forearm (a
foreshortened forearm that ends before the ring had the cue pulled 6 px towards the fingers)."""
THIN_FOREARM = 0.8
"""The wrist shows only where the forearm is clearly thinner than the palm (0.65 of it, seen
against the palm): edge-on, both are the palm's thickness and the plateau runs into the forearm."""
LONG_PLATEAU = 0.6
"""A plateau longer than this (palm radii) along the forearm is prolonged by fused or curled fingers."""
PLATEAU_END = 0.3
"""Width (palm radii) of the plateau's end at the forearm whose centroid locates it."""
PALM_BEYOND_PLATEAU_END = 1.0 - np.sqrt(PALM_PLATEAU**2 - (FOREARM_RADIUS / PALM_HALF_WIDTH) ** 2) - PLATEAU_END / 2
"""How far (palm radii) the palm centre lies beyond the plateau's end at the wrist, towards the
fingers. The palm is about as long as it is wide (half length 0.044 m, half width 0.043 m), so its
centre is one palm radius r from the wrist; on the axis at height y above the wrist the nearest
background is the forearm's edge at the wrist, √(f² + y²) away for a forearm of radius f, so the
plateau (≥ PALM_PLATEAU·r) begins at y = √(PALM_PLATEAU² r² − f²), 0.69 r, and the centroid of its
end lies PLATEAU_END/2 further in: 0.16 r short of the palm centre."""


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

    The palm comes from the skin's distance transform (:func:`palm_centre`), taken with the image border as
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
    dist = full = cv2.distanceTransform(cv2.copyMakeBorder(skin_px, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0), cv2.DIST_L2, 5)[1:-1, 1:-1]
    if near is not None:
        h, w = dist.shape
        yy, xx = np.ogrid[:h, :w]
        gated = np.where((xx - near[0]) ** 2 + (yy - near[1]) ** 2 <= gate_px**2, dist, 0)
        if gated.max() > 0:
            dist = gated
    _, palm_r, _, loc = cv2.minMaxLoc(dist)
    blob = next(b for b in found if b.mask[loc[1], loc[0]]).mask
    ys, xs = np.nonzero(blob)
    centre = palm_centre(dist, full, xs, ys, loc, palm_r)
    keep = np.hypot(xs - centre[0], ys - centre[1]) <= reach * palm_r
    ellipse = moment_ellipse(xs[keep], ys[keep])
    return HandObservation(centre, float(palm_r), ellipse, skin_px)


def palm_centre(dist: np.ndarray, full: np.ndarray, xs: np.ndarray, ys: np.ndarray, loc: tuple[int, int],
                palm_r: float) -> np.ndarray:
    """The palm centre (x, y) px of the blob with pixels ``xs``, ``ys``, from its distance transform
    ``dist`` (gated near the prediction; ``full`` ungated) whose maximum ``palm_r`` lies at ``loc``.

    Fused or curled fingers prolong the palm's distance-transform plateau towards the fingertips
    (the relaxed hand before a reach, seen from the front: the plateau ran a palm radius into the
    fingers, and its first maximum in raster order, at the fingers' end of an upright hand, put the
    palm cue 20–25 px, 40–50 mm, above the palm). Where the blob shows a forearm clearly thinner
    than the palm (:data:`FOREARM_RING`, :data:`FOREARM_CORE`, :data:`THIN_FOREARM`) and the
    plateau is long along it, the palm centre is the plateau's end at the wrist moved
    :data:`PALM_BEYOND_PLATEAU_END` palm radii towards the fingers. Otherwise (spread fingers, a
    fist, the hand edge-on) it is the centroid of the plateau (≥ 0.9 of the maximum) within half a
    palm radius of the maximum.
    """
    ring = np.hypot(xs - loc[0], ys - loc[1])
    forearm = (ring >= FOREARM_RING[0] * palm_r) & (ring <= FOREARM_RING[1] * palm_r)
    forearm &= full[ys, xs] >= FOREARM_CORE * palm_r
    if forearm.sum() >= 10 and full[ys[forearm], xs[forearm]].max() < THIN_FOREARM * palm_r:
        towards = np.array([xs[forearm].mean() - loc[0], ys[forearm].mean() - loc[1]])
        towards /= max(float(np.linalg.norm(towards)), 1e-9)
        py, px = np.nonzero(dist >= PALM_PLATEAU * palm_r)
        near = np.hypot(px - loc[0], py - loc[1]) < FOREARM_RING[0] * palm_r
        px, py = px[near], py[near]
        along = (px - loc[0]) * towards[0] + (py - loc[1]) * towards[1]
        if along.max() - along.min() > LONG_PLATEAU * palm_r:
            end = along >= along.max() - PLATEAU_END * palm_r
            return np.array([px[end].mean(), py[end].mean()]) - PALM_BEYOND_PLATEAU_END * palm_r * towards
    py, px = np.nonzero(dist >= 0.9 * palm_r)
    near_max = np.hypot(px - loc[0], py - loc[1]) < 0.5 * palm_r + 1
    return np.array([px[near_max].mean(), py[near_max].mean()])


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
