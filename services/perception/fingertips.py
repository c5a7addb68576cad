"""The fingertip tracker of one foveal view (thesis §5.3.5): the processing line of Fig 5.4.

Per frame: skin segmentation and morphology → multi-scale edges in a region of interest
around the hand (Eq 5.7–5.9) → Hough density for the current fingertip radius
(Eq 5.10–5.11) → maximum bins → (first frame) thumb-first labelling on the open hand, or
(later frames) AR(2) prediction (Eq 5.19–5.22), particle filter (Eq 5.12–5.14) and
mean-shift correction with radius re-estimation (Eq 5.15–5.18) → loss detection (a lost finger
follows the prediction) and re-initialisation of lost fingers near their predicted position, or,
while fingers stay lost, re-acquisition of the whole open hand.

A fingertip is a sphere, which projects to a circle of radius f·r/Z whatever the hand's
orientation, so its image radius changes only with its depth. Given each fingertip's depth in
the camera (its last triangulated position, else the hand's depth from the wide-view stereo
track), the radius is kept within ``radius_band`` of the initial radius scaled by the depth
change (a hand reaching out tilts its fingertips up to 30 % nearer the camera than its palm);
voting alone lets it creep (a centre that slips down the finger sees the tip's arc farther away,
votes a larger radius, slips further: 10–15 px in 2 s of a translation).

For speed the region of interest follows the predicted fingertips, and a region whose
fingertips are larger than ``max_working_radius`` px is processed at half resolution
(the results are mapped back to full-resolution pixels).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from services.perception.ar2 import FingertipMotionModel, link_lengths
from services.perception.edges import multiscale_edges
from services.perception.fingertip_pf import N_FINGERS, FingertipParticleFilter, contour_distance_map
from services.perception.hough import hough_accumulator, peaks, voter_radius
from services.perception.labelling import (
    finger_radius, label_fingertips, palm_centre, select_candidates, sweep_order, whole_hand_in_view,
)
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
    max_ring_skin: float = 0.7
    """A fingertip ends its finger: of a ring of 1.8 radii around it at most this fraction is skin
    (about a third for a fingertip, all of it for a point on the palm or a knuckle)."""
    surrounded_ratio: float = 0.8
    """A finger whose ring is mostly skin keeps its mean-shift result, tracked, within a radius of
    where the hand took it where the density there is at least this fraction of its reference (a
    fingertip seen in front of its neighbour has its whole arc, 1.1-1.3 of it; a point on the palm
    0.4); elsewhere it is lost and moves with the hand. With such fingers tracked, 0.7 kept the
    open/close motion's fingers curling in front of the palm 4.1 / 17.7 px off (mean / p95), 0.8
    3.8 / 10.6 px, 0.9 3.4 / 9.0 px but a third fewer of the medium wrap's closing fingertips."""
    min_blob_px: float = 400.0
    roi_margin_factor: float = 3.0
    radius_gain: float = 0.3
    radius_band: float = 0.1
    """With the hand's depth known, the radius stays within this fraction of f·r/Z."""
    max_working_radius: float = 16.0
    reacquire_every: int = 2
    """While fingers are lost, the views disagree or the fingers are out of their thumb-first order,
    every this many frames the tracker looks for the whole open hand and restarts on it where it
    disagrees with the track."""
    reset_after_doubtful_frames: int = 10
    """After this many frames in doubt (three or more fingers lost, or the fingers out of their
    thumb-first order) the track is dropped and the tracker initialises again on the next view of
    the whole open hand. With the track kept while the fingers were merely out of order (602cd29)
    the open/close motion's lost fingertips fell from 0.68 to 0.17 in one sequence, but the
    14-sequence run's grasps were tracked 12.5 / 61 px, 0.07 of their visible fingertips more than
    30 px off and not lost."""
    min_fan: float = np.radians(50.0)
    """The fingertips of the open hand fan out around the palm centre over at least this angle (rad;
    about 100° from thumb to pinkie): five peaks along the edge of a forearm whose hand is above the
    image were taken for the open hand."""
    min_openness: float = 0.85
    """A hand re-acquired during the track is the open hand: each of its fingertips reaches from the
    palm centre between this fraction and its inverse of that finger's reach in the most open hand
    seen (both in fingertip radii, so scale-free). A closing hand's curled fingers leave knuckles
    that end their fingers too; labelled as the open hand's fingertips they swapped the whole track
    (§8.2: knuckles detected instead of the fingertips during the closing movement). Per finger: the
    tripod's hand closed round the cylinder passed on the mean of the five (0.87-1.1 of the open
    hand's) with its pinkie at 0.52-0.85 of its open reach or its middle "fingertip" at 1.25, and
    every such whole-hand re-initialisation put the track 70-160 px off."""
    skin: SkinModel = field(default_factory=SkinModel)


@dataclass
class ViewEstimate:
    """One view's fingertips: uv (5, 2) px, radius (5,) px, confidence (5,) 0..1, lost (5,), re-initialised
    (lost fingers put on maximum bins near their estimates, §5.3.5, or the track restarted), restarted
    (the track started again on the whole open hand)."""

    uv: np.ndarray
    radius: np.ndarray
    confidence: np.ndarray
    lost: np.ndarray
    reinitialised: bool = False
    initialised: bool = False
    restarted: bool = False

    @staticmethod
    def nothing() -> "ViewEstimate":
        return ViewEstimate(np.zeros((N_FINGERS, 2)), np.zeros(N_FINGERS), np.zeros(N_FINGERS), np.ones(N_FINGERS, bool))


@dataclass
class Debug:
    """What the dashboards show, in full-image px: ROI origin (x, y) and scale, edge map and
    Hough density (ROI images at that scale), particles (M, 5, 2) and maximum bins (K, 2)."""

    origin: tuple[int, int] = (0, 0)
    scale: float = 1.0
    edges: np.ndarray | None = None
    hough: np.ndarray | None = None
    particles: np.ndarray | None = None
    bins: np.ndarray | None = None


@dataclass
class _Region:
    """A crop of the frame at a scale: full px = origin + local / scale."""

    origin: np.ndarray
    scale: float
    rgb: np.ndarray
    skin: np.ndarray

    def to_local(self, p: np.ndarray) -> np.ndarray:
        return (np.asarray(p) - self.origin) * self.scale

    def to_full(self, p: np.ndarray) -> np.ndarray:
        return self.origin + np.asarray(p) / self.scale


@dataclass(frozen=True)
class _OpenHand:
    """A detected open hand: labelled fingertips (5, 2) and radii (5,) full px, density · r (5,), palm centre (2,)."""

    tips: np.ndarray
    radii: np.ndarray
    strength: np.ndarray
    palm: np.ndarray

    @property
    def reach(self) -> np.ndarray:
        """Each fingertip's distance (5,) from the palm centre in fingertip radii."""
        return np.linalg.norm(self.tips - self.palm, axis=1) / max(float(np.median(self.radii)), 1e-9)


@dataclass(frozen=True)
class CameraMotion:
    """A camera's own motion between its previous frame and this one (the active head and eyes):
    intrinsics and poses (camera → base) then and now."""

    K_prev: np.ndarray
    T_prev: np.ndarray
    K: np.ndarray
    T: np.ndarray

    def map(self, points: np.ndarray, depth: np.ndarray | float | None = None) -> np.ndarray:
        """Previous pixels (..., 2) of points at ``depth`` (m along the previous optical axis,
        broadcast over ``points[..., 0]``) → their pixels now. The eyes turn about centres that the
        neck moves: a centimetre of camera translation shifts a point a metre away by f·t/Z, 10 px
        in a foveal view. Without a depth the points are taken at infinity (rotation only, the
        homography K Rᵀ R_prev K_prev⁻¹)."""
        p = np.asarray(points, float)
        ray = np.concatenate([(p - self.K_prev[:2, 2]) / np.diag(self.K_prev)[:2], np.ones(p.shape[:-1] + (1,))], -1)
        R = self.T[:3, :3].T @ self.T_prev[:3, :3]  # previous camera axes in the current camera
        cam = ray @ R.T
        if depth is not None:
            z = np.broadcast_to(np.asarray(depth, float), p.shape[:-1])[..., None]
            cam = cam * z + self.T[:3, :3].T @ (self.T_prev[:3, 3] - self.T[:3, 3])
        return cam[..., :2] / cam[..., 2:] * np.diag(self.K)[:2] + self.K[:2, 2]


def ring_skin_fraction(skin: np.ndarray, centres: np.ndarray, radii: np.ndarray, samples: int = 16) -> np.ndarray:
    """Per centre (K, 2) px, the fraction of ``samples`` points on the circle of its radius (K,)
    that are skin (outside the image counts as not skin)."""
    angle = np.linspace(0, 2 * np.pi, samples, endpoint=False)
    ring = centres[:, None, :] + np.asarray(radii)[:, None, None] * np.stack([np.cos(angle), np.sin(angle)], -1)[None]
    x, y = np.rint(ring[..., 0]).astype(int), np.rint(ring[..., 1]).astype(int)
    h, w = skin.shape
    inside = (x >= 0) & (x < w) & (y >= 0) & (y < h)
    on = np.zeros(x.shape, bool)
    on[inside] = skin[y[inside], x[inside]] > 0
    return on.mean(axis=1)


def fan_angle(points: np.ndarray, centre: np.ndarray) -> float:
    """The angle (rad) that ``points`` (K, 2) cover around ``centre``: 2π less the largest gap between them."""
    if len(points) < 2:
        return 0.0
    angle = np.sort(np.arctan2(points[:, 1] - centre[1], points[:, 0] - centre[0]))
    gaps = np.diff(np.concatenate([angle, angle[:1] + 2 * np.pi]))
    return float(2 * np.pi - gaps.max())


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
        self.initial_depth: np.ndarray | None = None
        self.open_reach = np.zeros(N_FINGERS)
        self.frames_without_hand = 0
        self.frames_incomplete = 0
        self.frames_doubtful = 0
        self.crossed = False
        self.suspect = False
        self.hand_step = np.zeros(2)

    # -- the processing line ---------------------------------------------------------------

    def process(self, rgb: np.ndarray, ego_motion: CameraMotion | None = None, depth_m: float | np.ndarray | None = None,
                suspect: bool = False, hand_step_px: np.ndarray | None = None) -> ViewEstimate:
        """Track one frame; never raises on image content (black, saturated, no hand).

        ``ego_motion`` is the camera's own motion since the previous frame (the active head);
        ``depth_m`` the fingertips' depths (5,) or the hand's depth in this camera when known (it
        scales the fingertip radii);
        ``suspect`` says the other view disagreed with this one's fingertips (they did not match
        on the epipolar lines), which, like a lost finger, makes the tracker look for the open hand;
        ``hand_step_px`` the hand's own motion (px, this camera) since the previous frame, from the
        wide views' stereo hand track, when known: fingers none of which is seen move with it.
        """
        self.suspect = suspect
        self.hand_step = np.zeros(2) if hand_step_px is None else np.asarray(hand_step_px, float)
        depth = None if depth_m is None else np.broadcast_to(np.asarray(depth_m, float), (N_FINGERS,))
        self.depth = depth if depth is not None and np.all(np.isfinite(depth) & (depth > 0.05)) else None
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[0] < 16 or rgb.shape[1] < 16:
            raise ValueError(f"expected an RGB image, got shape {rgb.shape}")
        if not self.initialised:
            return self._initialise(rgb)
        if ego_motion is not None:
            self._compensate(ego_motion)
        tracked = self._track(rgb)
        if not self.initialised:
            return tracked
        return self._reacquire(rgb, tracked)

    def _compensate(self, motion: CameraMotion) -> None:
        """Move every image-space state by the camera's own motion."""
        depth = self.depth
        self.tips = motion.map(self.tips, depth)
        self.previous = motion.map(self.previous, depth)
        self.palm = motion.map(self.palm, None if depth is None else float(depth.mean()))
        self.pf.particles = motion.map(self.pf.particles, depth)

    def _no_hand(self) -> ViewEstimate:
        self.frames_without_hand += 1
        self.lost[:] = True
        self._carry_with_hand()
        if self.frames_without_hand > 15:
            self.initialised = False
        self.debug = Debug()
        return self._estimate(reinitialised=False)

    def _region(self, rgb: np.ndarray, around: np.ndarray, margin: float, radius: float) -> _Region | None:
        """The crop around ``around`` (K, 2) with its skin mask, or None without enough skin (no hand)."""
        h, w = rgb.shape[:2]
        lo = np.floor(around.min(axis=0) - margin).astype(int)
        hi = np.ceil(around.max(axis=0) + margin).astype(int)
        x0, y0 = int(np.clip(lo[0], 0, w - 8)), int(np.clip(lo[1], 0, h - 8))
        x1, y1 = int(np.clip(hi[0], x0 + 8, w)), int(np.clip(hi[1], y0 + 8, h))
        crop = np.ascontiguousarray(rgb[y0:y1, x0:x1])
        scale = 1.0 if radius <= self.config.max_working_radius else 0.5
        if scale != 1.0:
            crop = cv2.resize(crop, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        skin = skin_mask(crop, self.config.skin)
        if np.count_nonzero(skin) < self.config.min_blob_px * scale**2:
            return None
        return _Region(np.array([x0, y0], float), scale, crop, skin)

    def _observe(self, region: _Region, radius: float):
        """Edges, Hough density and maximum bins of a region (all in local px of the region)."""
        gray = cv2.cvtColor(region.rgb, cv2.COLOR_RGB2GRAY)
        skin = region.skin
        near_skin = cv2.dilate(skin, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))) > 0
        edge_map = multiscale_edges(gray, n_pixels=int(640 * 480 * region.scale**2), mask=near_skin)
        edges = edge_map.edges
        ys, xs = np.nonzero(edges)
        points = np.column_stack([xs, ys]).astype(np.float32)
        theta = edge_map.theta[ys, xs]
        density = hough_accumulator(points, theta, radius, gray.shape, foreground=skin)
        top = float(density.max()) if density.size else 0.0
        bins, values = peaks(density, min_distance=radius, threshold=self.config.bin_threshold * top,
                             max_peaks=self.config.max_bins)
        self.debug = Debug(origin=tuple(int(v) for v in region.origin), scale=region.scale, edges=edges,
                           hough=density, bins=region.to_full(bins))
        return points, theta, density, bins, values

    def _detect_open_hand(self, rgb: np.ndarray) -> "_OpenHand | str":
        """The five labelled fingertips of the whole open hand in view (thesis §5.3.5,
        Initialization), or why there are none: ``"no hand"`` (no skin blob) or ``"not open"``."""
        found = blobs(skin_mask(rgb, self.config.skin), min_area=self.config.min_blob_px, max_blobs=1)
        if not found:
            return "no hand"
        hand_mask = found[0].mask.astype(np.uint8) * 255
        if not whole_hand_in_view(hand_mask):
            return "not open"
        centre, palm_r, dist = palm_centre(hand_mask)
        h, w = hand_mask.shape
        if not self.open_reach.any() and min(centre[0], centre[1], w - 1 - centre[0], h - 1 - centre[1]) < palm_r:
            # the first open hand shows its palm (§5.3.5); a palm cut by the border was a forearm whose
            # hand is above the view. Later, with the gaze on the fingertips, the palm is often cut, and
            # the reach of the first open hand tells a forearm apart (min_openness)
            return "not open"
        radius_full = finger_radius(dist, centre, palm_r)
        ys, xs = np.nonzero(hand_mask)
        region = self._region(rgb, np.column_stack([xs, ys]).astype(float), 2 * radius_full, radius_full)
        if region is None:
            return "no hand"
        radius = radius_full * region.scale
        points, theta, density, bins, values = self._observe(region, radius)
        chosen = select_candidates(region.to_full(bins), values, centre, palm_r, dist, tip_radius=radius_full)
        full_bins = region.to_full(bins[chosen]) if len(chosen) else np.zeros((0, 2))
        margin = 1.2 * radius_full  # each fingertip's circle wholly in the image
        inside = np.all((full_bins > margin) & (full_bins < [w - margin, h - margin]))
        apart = len(full_bins) < 2 or np.min(np.linalg.norm(full_bins[:, None] - full_bins[None], axis=-1)
                                             + 1e9 * np.eye(len(full_bins))) > 1.5 * radius_full
        if len(chosen) < N_FINGERS or not inside or not apart or radius_full < 3.0 or fan_angle(full_bins, centre) < self.config.min_fan:
            return "not open"
        tips = region.to_local(label_fingertips(region.to_full(bins[chosen]), centre, self.config.handedness))
        refined = mean_shift(density, tips, np.full(N_FINGERS, 0.3 * radius), sigma_bounds=(0.2 * radius, 0.4 * radius))
        radii, _ = voter_radius(refined.centres, points, theta, np.full(N_FINGERS, radius))
        return _OpenHand(region.to_full(refined.centres), radii / region.scale, refined.density * radius, centre)

    def _initialise(self, rgb: np.ndarray) -> ViewEstimate:
        found = self._detect_open_hand(rgb)
        if found == "no hand":
            return self._no_hand()
        if isinstance(found, str) or not self._open(found):
            self.lost[:] = True
            return self._estimate(reinitialised=False)
        # the reach of the most open hand seen: set by a re-initialisation on a hand closed round the
        # object (its knuckles at 0.91 of the first reach), it let every later one on a hand less open
        self.open_reach = np.maximum(self.open_reach, found.reach)
        return self._adopt(found)

    def _open(self, hand: "_OpenHand") -> bool:
        """Whether every finger of ``hand`` reaches as far as in the most open hand seen, within
        :attr:`TrackerConfig.min_openness` (the first open hand passes)."""
        if not self.open_reach.any():
            return True
        ratio = hand.reach / self.open_reach
        return bool(np.all((ratio >= self.config.min_openness) & (ratio <= 1.0 / self.config.min_openness)))

    def _adopt(self, hand: "_OpenHand") -> ViewEstimate:
        """Start the track on a detected open hand."""
        self.tips = hand.tips.copy()
        self.previous = self.tips.copy()
        self.radii = hand.radii.copy()
        self.initial_radii = self.radii.copy()
        self.reference = np.maximum(hand.strength, 1e-6)  # density · r is scale-free
        self.link_mean = link_lengths(self.tips)
        self.lost[:] = False
        self.palm = hand.palm.copy()
        self.initial_depth = self.depth
        self.frames_incomplete = 0
        self.frames_doubtful = 0
        self.crossed = False
        self.initialised = True
        self.frames_without_hand = 0
        self.pf.initialise(self.tips)
        self.debug.particles = self.pf.particles.copy()
        return self._estimate(reinitialised=True, density=hand.strength, restarted=True)

    def _reacquire(self, rgb: np.ndarray, tracked: ViewEstimate) -> ViewEstimate:
        """While the track is incomplete or in doubt (a finger lost, the other view disagreeing, the
        fingers out of order), look for the whole open hand every ``reacquire_every`` frames and
        restart on it where it disagrees with the track (a finger lost, or one farther than a
        fingertip radius from its detection): the open hand's labelling is the reliable one, a
        track that lost or swapped fingers is not."""
        in_doubt = tracked.lost.any() or self.suspect or self.crossed
        self.frames_incomplete = self.frames_incomplete + 1 if in_doubt else 0
        if self.frames_incomplete == 0 or self.frames_incomplete % self.config.reacquire_every:
            return tracked
        found = self._detect_open_hand(rgb)
        if isinstance(found, str):
            return tracked
        lo, hi = self._radius_bounds()
        if not 0.8 * np.median(lo) <= np.median(found.radii) <= 1.2 * np.median(hi):
            return tracked  # not the fingertips of this hand at this depth (a knuckle row, the palm's edge)
        if not self._open(found):
            return tracked  # a closing hand: some of its "fingertips" are knuckles
        off = np.linalg.norm(found.tips - tracked.uv, axis=1)
        if not tracked.lost.any() and np.all(off < np.maximum(found.radii, 1.0)):
            return tracked
        return self._adopt(found)

    def _track(self, rgb: np.ndarray) -> ViewEstimate:
        cfg = self.config
        radius_full = float(np.median(self.radii))
        displacement = self.motion.displacement(self.tips, self.previous, self.link_mean)
        predicted = self.tips + displacement
        region = self._region(rgb, predicted, cfg.roi_margin_factor * radius_full + 8, radius_full)
        if region is None:
            return self._no_hand()
        self.frames_without_hand = 0
        s = region.scale
        radius = radius_full * s
        radii_local = self.radii * s
        points, theta, density, bins, values = self._observe(region, radius)
        if len(bins) == 0:  # nothing seen: the fingertips move with the hand (no motion of their own)
            self.lost[:] = True
            self._carry_with_hand()
            return self._estimate(reinitialised=False)
        # particle filter in the region's local pixels
        order = sweep_order(bins, region.to_local(self.palm), cfg.handedness)
        distance_map = contour_distance_map(bins, order, density.shape)
        self.pf.particles = region.to_local(self.pf.particles)
        self.pf.resample()
        self.pf.predict(displacement * s, scale=s)
        self.pf.weigh(bins, distance_map)
        estimate = self.pf.estimate()
        # coarse to fine: a wide kernel reaches a fingertip that moved, a narrow one then keeps off the finger's ridge
        coarse = mean_shift(density, estimate, 0.6 * radii_local, sigma_bounds=(0.5 * radii_local, 0.8 * radii_local), max_iterations=8)
        refined = mean_shift(density, coarse.centres, 0.3 * radii_local, sigma_bounds=(0.2 * radii_local, 0.4 * radii_local))
        refined = self._separate(density, estimate, refined, radii_local)
        centres_local = refined.centres.copy()
        # loss detection: weak density, off the skin, or two fingers on one bin
        strength = refined.density * radius  # scale-free, like the reference
        lost = strength < cfg.loss_ratio * self.reference
        hh, ww = region.skin.shape
        iy = np.clip(np.rint(centres_local[:, 1]).astype(int), 0, hh - 1)
        ix = np.clip(np.rint(centres_local[:, 0]).astype(int), 0, ww - 1)
        lost |= region.skin[iy, ix] == 0
        for j in range(N_FINGERS):
            for k in range(j + 1, N_FINGERS):
                if np.linalg.norm(centres_local[j] - centres_local[k]) < 0.8 * radius:
                    lost[j if refined.density[j] < refined.density[k] else k] = True
        # skin all round: on the palm or a knuckle, or a fingertip seen in front of its neighbour
        # finger (the fingers close up as the reaching hand turns them down). Moved with the hand it
        # keeps its mean-shift result within a radius where that has a fingertip's density, and is
        # tracked (the stereo pair confirms it); elsewhere it strays and is lost (the hand turning
        # its fingers moves each its own way: moved with the seen fingers' mean step alone, a ring
        # finger fell 30 px behind in two frames, was re-initialised on its knuckle and tracked
        # there, 50-110 px off and confirmed by both views). Lost as well, the kept ones were lost
        # in both views (2-10 px from their tips) through the reach and closing of the grasps: the
        # tripod's thumb, index and middle finger from mid-reach on (perc10)
        surrounded = ~lost & (ring_skin_fraction(region.skin, centres_local, 1.8 * radii_local) > cfg.max_ring_skin)
        # a lost finger is not seen: it moves with the seen ones (their mean step), with no motion of
        # its own; moved by its own prediction, the velocity it had when lost (or a re-initialisation's
        # jump) was extrapolated frame after frame, and the link model grew it: a thumb lost over the
        # palm ran 1000 px off in 12 frames and took the view's track with it
        tips_local = region.to_local(self.tips)
        seen = ~lost & ~surrounded
        step = (centres_local - tips_local)[seen].mean(axis=0) if seen.any() else self.hand_step * s
        with_hand = tips_local + step
        strays = surrounded & ((np.linalg.norm(centres_local - with_hand, axis=1) >= radii_local)
                               | (strength < cfg.surrounded_ratio * self.reference))
        centres_local[lost | strays] = with_hand[lost | strays]
        self.pf.shift(centres_local - estimate)
        reinitialised = False
        unseen = lost | surrounded
        if lost.any():
            reinitialised = self._reinitialise(lost, centres_local, bins, values, radius, region)
        lost |= strays
        good = ~lost & ~surrounded
        new_radii, voters = voter_radius(centres_local, points, theta, radii_local)
        gain = cfg.radius_gain * (good & (voters >= 5))
        self.radii = np.clip((1 - gain) * self.radii + gain * new_radii / s, *self._radius_bounds())
        self.reference[good] = 0.9 * self.reference[good] + 0.1 * strength[good]
        centres = region.to_full(centres_local)
        self.debug.particles = region.to_full(self.pf.particles)
        self.pf.particles = region.to_full(self.pf.particles)
        self.palm = self.palm + (centres - self.tips)[good].mean(axis=0) if good.any() else self.palm
        self.previous, self.tips = self.tips, centres
        # a finger not seen, or put on a new bin, moved only as the hand did
        self.previous[unseen] = centres[unseen] - step / s
        self.link_mean = 0.95 * self.link_mean + 0.05 * link_lengths(centres)
        self.lost = lost
        self.crossed = not np.array_equal(sweep_order(centres, centres.mean(axis=0), cfg.handedness), np.arange(N_FINGERS))
        self.frames_doubtful = self.frames_doubtful + 1 if lost.sum() >= 3 or self.crossed else 0
        if self.frames_doubtful > cfg.reset_after_doubtful_frames:
            self.initialised = False
        return self._estimate(reinitialised=reinitialised, density=strength)

    def _carry_with_hand(self) -> None:
        """No finger seen: all move by the hand's own image motion (:attr:`hand_step`), with no motion
        of their own. Held in place instead, the fingertips of a hand closing behind the object fell
        behind the reaching hand by 400-700 px in a few sets, and the track was lost for good."""
        self.tips = self.tips + self.hand_step
        self.palm = self.palm + self.hand_step
        self.pf.particles = self.pf.particles + self.hand_step
        self.previous = self.tips - self.hand_step

    @staticmethod
    def _separate(density: np.ndarray, estimate: np.ndarray, refined, radii: np.ndarray):
        """Two fingers whose mean shift ended on one peak (closer than 0.8 radii): the wide kernel of
        the coarse pass reached the neighbour's stronger fingertip (adjacent fingers touch as the hand
        closes). The weaker one is refined again from its particle estimate with the narrow kernel
        only, which stays on its own peak; where they still meet, loss detection takes one."""
        centres, dens = refined.centres.copy(), refined.density.copy()
        for j in range(N_FINGERS):
            for k in range(j + 1, N_FINGERS):
                if np.linalg.norm(centres[j] - centres[k]) < 0.8 * min(radii[j], radii[k]):
                    weak = j if dens[j] < dens[k] else k
                    again = mean_shift(density, estimate[weak:weak + 1], 0.3 * radii[weak:weak + 1],
                                       sigma_bounds=(0.2 * radii[weak], 0.4 * radii[weak]))
                    centres[weak], dens[weak] = again.centres[0], again.density[0]
        return replace(refined, centres=centres, density=dens)

    def _radius_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Allowed radii (px): f·r/Z from the initial radius and the depth change, ± ``radius_band``;
        without depths a wide band around the initial radius."""
        if self.depth is None or self.initial_depth is None:
            return 0.75 * self.initial_radii, 1.35 * self.initial_radii
        expected = self.initial_radii * self.initial_depth / self.depth
        return (1 - self.config.radius_band) * expected, (1 + self.config.radius_band) * expected

    def _reinitialise(self, lost: np.ndarray, centres: np.ndarray, bins: np.ndarray, values: np.ndarray,
                      radius: float, region: _Region) -> bool:
        """Put each lost finger on the strongest free bin near its predicted position ``centres`` that
        keeps the fingers' arrangement in polar space (thesis §8.2: a search for maximum bins in the
        vicinity of the last estimate, the fingers arranged by their positions in polar space); local px.

        A bin is free farther than 1.5 radii from every seen fingertip (the initialisation's spacing:
        a bin nearer lies on a seen finger, below its tip), and taking it must keep the seen fingers
        and this one in thumb-first sweep order around the palm (a lost ring finger put on the middle
        finger's shaft, or the pinkie on the index's knuckle, leaves it).
        """
        last = centres.copy()
        found = False
        palm = region.to_local(self.palm)
        tip_like = ring_skin_fraction(region.skin, bins, np.full(len(bins), 1.8 * radius)) <= self.config.max_ring_skin
        for j in np.nonzero(lost)[0]:
            near = tip_like & (np.linalg.norm(bins - last[j], axis=1) < self.config.reinit_radius_factor * radius)
            if (~lost).any():
                near &= np.linalg.norm(bins[:, None] - centres[~lost][None], axis=-1).min(axis=1) > 1.5 * radius
            for best in np.nonzero(near)[0][np.argsort(-values[near])]:
                seen = ~lost
                seen[j] = True
                trial = centres.copy()
                trial[j] = bins[best]
                if np.array_equal(sweep_order(trial[seen], palm, self.config.handedness), np.arange(seen.sum())):
                    centres[j] = bins[best]
                    lost[j] = False
                    found = True
                    break
        if found:
            self.pf.initialise(centres, spread_px=1.0)
        return found

    def _estimate(self, reinitialised: bool, density: np.ndarray | None = None, restarted: bool = False) -> ViewEstimate:
        if density is None or not self.initialised:
            confidence = np.zeros(N_FINGERS)
        else:
            confidence = np.clip(density / np.maximum(self.reference, 1e-9), 0.0, 1.0) * ~self.lost
        return ViewEstimate(self.tips.copy(), self.radii.copy(), confidence, self.lost.copy(),
                            reinitialised=reinitialised, initialised=self.initialised, restarted=restarted)
