"""The fingertip tracker of one foveal view (thesis §5.3.5): the processing line of Fig 5.4.

Per frame: skin segmentation and morphology → multi-scale edges in a region of interest
around the hand (Eq 5.7–5.9) → Hough density for the current fingertip radius
(Eq 5.10–5.11) → maximum bins → (first frame) thumb-first labelling on the open hand, or
(later frames) AR(2) prediction (Eq 5.19–5.22), particle filter (Eq 5.12–5.14) and
mean-shift correction with radius re-estimation (Eq 5.15–5.18) → loss detection and
re-initialisation of lost fingers near their last estimate.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from services.perception.ar2 import FingertipMotionModel, link_lengths
from services.perception.edges import multiscale_edges
from services.perception.fingertip_pf import N_FINGERS, FingertipParticleFilter, contour_distance_map
from services.perception.hough import hough_accumulator, peaks, voter_radius
from services.perception.labelling import finger_radius, label_fingertips, palm_centre, select_candidates, sweep_order
from services.perception.meanshift import mean_shift
from services.perception.skin import SkinModel, blobs, skin_mask


@dataclass(frozen=True)
class TrackerConfig:
    """Tuning of one fingertip tracker (pixels unless stated)."""

    handedness: str = "right"
    n_particles: int = 600
    max_bins: int = 16
    bin_threshold: float = 0.12
    """Maximum bins weaker than this fraction of the strongest are ignored."""
    loss_ratio: float = 0.3
    """A finger is lost when its density falls below this fraction of its running reference."""
    reinit_radius_factor: float = 3.0
    min_blob_px: float = 400.0
    roi_margin_factor: float = 4.0
    radius_gain: float = 0.3
    skin: SkinModel = field(default_factory=SkinModel)


@dataclass
class ViewEstimate:
    """One view's fingertips: uv (5, 2) px, radius (5,) px, confidence (5,) 0..1, lost (5,), re-initialised."""

    uv: np.ndarray
    radius: np.ndarray
    confidence: np.ndarray
    lost: np.ndarray
    reinitialised: bool = False
    initialised: bool = False

    @staticmethod
    def nothing() -> "ViewEstimate":
        return ViewEstimate(np.zeros((N_FINGERS, 2)), np.zeros(N_FINGERS), np.zeros(N_FINGERS), np.ones(N_FINGERS, bool))


@dataclass
class Debug:
    """What the dashboards show: ROI origin (x, y), edge map, Hough density, particles and bins (full-image px)."""

    origin: tuple[int, int] = (0, 0)
    edges: np.ndarray | None = None
    hough: np.ndarray | None = None
    particles: np.ndarray | None = None
    bins: np.ndarray | None = None


class FingertipTracker:
    """Tracks the five fingertips of one hand in one view; :meth:`process` takes an RGB frame."""

    def __init__(self, config: TrackerConfig = TrackerConfig(), motion: FingertipMotionModel | None = None, seed: int = 0):
        self.config = config
        self.motion = motion or FingertipMotionModel.load()
        self.pf = FingertipParticleFilter(n_particles=config.n_particles, seed=seed)
        self.debug = Debug()
        self.reset()

    def reset(self) -> None:
        """Forget the track; the next frame initialises on the open hand."""
        self.initialised = False
        self.tips = np.zeros((N_FINGERS, 2))
        self.previous = np.zeros((N_FINGERS, 2))
        self.radii = np.zeros(N_FINGERS)
        self.initial_radii = np.zeros(N_FINGERS)
        self.reference = np.zeros(N_FINGERS)
        self.link_mean = np.zeros(N_FINGERS)
        self.lost = np.ones(N_FINGERS, bool)
        self.palm = np.zeros(2)
        self.frames_without_hand = 0

    # -- the processing line ---------------------------------------------------------------

    def process(self, rgb: np.ndarray) -> ViewEstimate:
        """Track one frame; never raises on image content (black, saturated, no hand)."""
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[0] < 16 or rgb.shape[1] < 16:
            raise ValueError(f"expected an RGB image, got shape {rgb.shape}")
        mask = skin_mask(rgb, self.config.skin)
        found = blobs(mask, min_area=self.config.min_blob_px, max_blobs=1)
        if not found:
            return self._no_hand()
        hand = found[0]
        hand_mask = hand.mask.astype(np.uint8) * 255
        if not self.initialised:
            return self._initialise(rgb, hand_mask)
        return self._track(rgb, hand_mask)

    def _no_hand(self) -> ViewEstimate:
        self.frames_without_hand += 1
        self.lost[:] = True
        if self.frames_without_hand > 15:
            self.initialised = False
        self.debug = Debug()
        return self._estimate(reinitialised=False)

    def _observe(self, rgb: np.ndarray, hand_mask: np.ndarray, roi: tuple[int, int, int, int], radius: float):
        """Edges, Hough density and maximum bins in the ROI (x0, y0, x1, y1); bins in ROI px."""
        x0, y0, x1, y1 = roi
        gray = cv2.cvtColor(np.ascontiguousarray(rgb[y0:y1, x0:x1]), cv2.COLOR_RGB2GRAY)
        skin = hand_mask[y0:y1, x0:x1]
        edge_map = multiscale_edges(gray, n_pixels=rgb.shape[0] * rgb.shape[1])
        near_skin = cv2.dilate(skin, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))) > 0
        edges = edge_map.edges & near_skin
        ys, xs = np.nonzero(edges)
        points = np.column_stack([xs, ys]).astype(np.float32)
        theta = edge_map.theta[ys, xs]
        density = hough_accumulator(points, theta, radius, gray.shape, foreground=skin)
        top = float(density.max()) if density.size else 0.0
        bins, values = peaks(density, min_distance=radius, threshold=self.config.bin_threshold * top,
                             max_peaks=self.config.max_bins)
        self.debug = Debug(origin=(x0, y0), edges=edges, hough=density, bins=bins + [x0, y0])
        return points, theta, density, bins, values

    def _roi(self, shape: tuple[int, ...], around: np.ndarray, margin: float) -> tuple[int, int, int, int]:
        lo = np.floor(around.min(axis=0) - margin).astype(int)
        hi = np.ceil(around.max(axis=0) + margin).astype(int)
        x0, y0 = max(lo[0], 0), max(lo[1], 0)
        x1, y1 = min(hi[0], shape[1]), min(hi[1], shape[0])
        return x0, y0, max(x1, x0 + 8), max(y1, y0 + 8)

    def _initialise(self, rgb: np.ndarray, hand_mask: np.ndarray) -> ViewEstimate:
        centre, palm_r, dist = palm_centre(hand_mask)
        radius = finger_radius(dist, centre, palm_r)
        ys, xs = np.nonzero(hand_mask)
        roi = self._roi(rgb.shape, np.column_stack([xs, ys]).astype(float), 2 * radius)
        points, theta, density, bins, values = self._observe(rgb, hand_mask, roi, radius)
        origin = np.array(roi[:2], float)
        chosen = select_candidates(bins + origin, values, centre, palm_r)
        if len(chosen) < N_FINGERS:
            self.lost[:] = True
            return self._estimate(reinitialised=False)
        tips = label_fingertips(bins[chosen] + origin, centre, self.config.handedness)
        refined = mean_shift(density, tips - origin, np.full(N_FINGERS, 0.3 * radius), sigma_bounds=(0.2 * radius, 0.4 * radius))
        radii, _ = voter_radius(refined.centres, points, theta, np.full(N_FINGERS, radius))
        self.tips = refined.centres + origin
        self.previous = self.tips.copy()
        self.radii = radii
        self.initial_radii = radii.copy()
        self.reference = np.maximum(refined.density, 1e-6)
        self.link_mean = link_lengths(self.tips)
        self.lost[:] = False
        self.palm = centre
        self.initialised = True
        self.frames_without_hand = 0
        self.pf.initialise(self.tips)
        self.debug.particles = self.pf.particles.copy()
        return self._estimate(reinitialised=True, density=refined.density)

    def _track(self, rgb: np.ndarray, hand_mask: np.ndarray) -> ViewEstimate:
        cfg = self.config
        self.frames_without_hand = 0
        radius = float(np.median(self.radii))
        displacement = self.motion.displacement(self.tips, self.previous, self.link_mean)
        predicted = self.tips + displacement
        roi = self._roi(rgb.shape, np.vstack([predicted, self.palm[None]]), cfg.roi_margin_factor * radius + 10)
        points, theta, density, bins, values = self._observe(rgb, hand_mask, roi, radius)
        origin = np.array(roi[:2], float)
        if len(bins) == 0:
            self.lost[:] = True
            self.previous, self.tips = self.tips, predicted
            return self._estimate(reinitialised=False)
        # particle filter in ROI coordinates
        self.pf.particles -= origin
        order = sweep_order(bins, self.palm - origin, cfg.handedness)
        distance_map = contour_distance_map(bins, order, density.shape)
        self.pf.resample()
        self.pf.predict(displacement)
        self.pf.weigh(bins, distance_map)
        estimate = self.pf.estimate()
        refined = mean_shift(density, estimate, 0.3 * self.radii, sigma_bounds=(0.2 * self.radii, 0.4 * self.radii))
        self.pf.shift(refined.centres - estimate)
        self.debug.particles = self.pf.particles + origin
        self.pf.particles += origin
        centres = refined.centres + origin
        # loss detection: weak density, off the skin, or two fingers on one bin
        lost = refined.density < cfg.loss_ratio * self.reference
        iy = np.clip(np.rint(centres[:, 1]).astype(int), 0, hand_mask.shape[0] - 1)
        ix = np.clip(np.rint(centres[:, 0]).astype(int), 0, hand_mask.shape[1] - 1)
        lost |= hand_mask[iy, ix] == 0
        for j in range(N_FINGERS):
            for k in range(j + 1, N_FINGERS):
                if np.linalg.norm(centres[j] - centres[k]) < 0.8 * radius:
                    weaker = j if refined.density[j] < refined.density[k] else k
                    lost[weaker] = True
        reinitialised = False
        if lost.any():
            reinitialised = self._reinitialise(lost, centres, bins + origin, values, radius)
        density_now = refined.density.copy()
        good = ~lost
        radii, voters = voter_radius(centres - origin, points, theta, self.radii)
        gain = cfg.radius_gain * (good & (voters >= 5))
        self.radii = np.clip((1 - gain) * self.radii + gain * radii, 0.75 * self.initial_radii, 1.35 * self.initial_radii)
        self.reference[good] = 0.9 * self.reference[good] + 0.1 * density_now[good]
        self.previous, self.tips = self.tips, centres
        self.link_mean = 0.95 * self.link_mean + 0.05 * link_lengths(centres)
        ys, xs = np.nonzero(hand_mask[roi[1]:roi[3], roi[0]:roi[2]])
        if len(xs):
            self.palm = 0.8 * self.palm + 0.2 * (palm_centre(hand_mask[roi[1]:roi[3], roi[0]:roi[2]])[0] + origin)
        self.lost = lost
        return self._estimate(reinitialised=reinitialised, density=density_now)

    def _reinitialise(self, lost: np.ndarray, centres: np.ndarray, bins: np.ndarray, values: np.ndarray, radius: float) -> bool:
        """Put each lost finger on the strongest free bin near its last estimate (thesis §8.2)."""
        taken = centres[~lost]
        found = False
        for j in np.nonzero(lost)[0]:
            near = np.linalg.norm(bins - self.tips[j], axis=1) < self.config.reinit_radius_factor * radius
            if len(taken):
                free = np.linalg.norm(bins[:, None] - taken[None], axis=-1).min(axis=1) > radius
                near &= free
            if near.any():
                best = np.nonzero(near)[0][np.argmax(values[near])]
                centres[j] = bins[best]
                lost[j] = False
                taken = np.vstack([taken, bins[best][None]])
                found = True
        if found:
            self.pf.initialise(centres, spread_px=1.0)
        return found

    def _estimate(self, reinitialised: bool, density: np.ndarray | None = None) -> ViewEstimate:
        if density is None or not self.initialised:
            confidence = np.zeros(N_FINGERS)
        else:
            confidence = np.clip(density / np.maximum(self.reference, 1e-9), 0.0, 1.0) * ~self.lost
        return ViewEstimate(self.tips.copy(), self.radii.copy(), confidence, self.lost.copy(),
                            reinitialised=reinitialised, initialised=self.initialised)
