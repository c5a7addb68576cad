"""Objects by colour in the wide views (DESIGN §4 Object knowledge, thesis §8.5).

The robot knows its objects (the catalog of ``grasp.objects``): shape, size and one
saturated colour each. Each wide image is segmented by hue against the catalog colours;
the silhouette centroids of an object in the two views are triangulated (a silhouette
centroid, unlike a surface point, lies near the projection of the centre). Every
object has its own colour, so the colour names the catalog entry, and with it the shape and
the size. The triangulated centroid is then corrected with the known model
(:func:`refine_centre`), since an obliquely seen silhouette's centroid is not the centre's
projection. (A silhouette's width is no good size measure in the wide-angle views: perspective
widens an off-axis object's outline by a third).

A silhouette cut by the image border (the head follows the demonstrator's hand, so the object
drifts out of the wide views) or partly hidden (by the hand) has its centroid far from the
centre's projection: 30–70 mm of error in the triangulated centre. Such an estimate is
*incomplete* (:attr:`ObjectEstimate.complete`: a truncated silhouette, or less area than the
model predicts). :class:`ObjectMemory` keeps the last complete estimate of each object (objects
stand still between grasps) and reports it while the views show only part of the object in
the place it is remembered at; a part seen elsewhere means the object was moved, and it is
forgotten until it is seen whole again.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from services.perception import stereo
from services.perception.skin import clean_mask


@dataclass(frozen=True)
class ObjectPrior:
    """What the robot knows of one object: id, shape, colour (0..1) and bounding half extents (m, object frame)."""

    object_id: str
    shape: str
    rgb: tuple[float, float, float]
    half_extents: np.ndarray

    @property
    def hue(self) -> float:
        """OpenCV hue (0..180) of the colour."""
        ref = np.uint8([[np.clip(np.asarray(self.rgb) * 255, 0, 255)]])
        return float(cv2.cvtColor(ref, cv2.COLOR_RGB2HSV)[0, 0, 0])


def priors_from_catalog() -> list[ObjectPrior]:
    """The object priors from ``grasp.objects.catalog()``."""
    from grasp.objects import catalog

    return [ObjectPrior(o.object_id, o.shape, tuple(o.rgb), np.asarray(o.bounding_half_extents, float))
            for o in catalog().values()]


@dataclass(frozen=True)
class Silhouette:
    """An object's pixels in one view: centroid (x, y), area px², bounding box (x, y, w, h), and
    whether the silhouette touches the image border (``truncated``)."""

    centroid: np.ndarray
    area: float
    bbox: tuple[int, int, int, int]
    truncated: bool = False


def segment_objects(rgb: np.ndarray, priors: list[ObjectPrior], hue_tol: float = 6.0, sat_min: int = 110,
                    val_min: int = 40, min_area: float = 40.0) -> dict[str, Silhouette]:
    """The largest silhouette of each catalog object visible in ``rgb``, by nearest catalog hue."""
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    hue = hsv[..., 0].astype(np.int16)
    saturated = (hsv[..., 1] >= sat_min) & (hsv[..., 2] >= val_min)
    hues = np.array([p.hue for p in priors])
    out: dict[str, Silhouette] = {}
    for prior, h in zip(priors, hues):
        diff = np.abs(hue - h)
        diff = np.minimum(diff, 180 - diff)
        # nearest catalog hue only, so neighbouring hues do not share pixels
        others = np.delete(hues, priors.index(prior))
        margin = min(hue_tol, 0.5 * float(np.min(np.minimum(np.abs(others - h), 180 - np.abs(others - h))))) if len(others) else hue_tol
        mask = clean_mask(((diff <= margin) & saturated).astype(np.uint8) * 255, 3, 3)
        n, labels, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if n <= 1:
            continue
        best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        area = float(stats[best, cv2.CC_STAT_AREA])
        if area < min_area:
            continue
        x, y, w, hgt = (int(stats[best, k]) for k in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP, cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT))
        truncated = x <= 0 or y <= 0 or x + w >= rgb.shape[1] or y + hgt >= rgb.shape[0]
        out[prior.object_id] = Silhouette(np.asarray(centroids[best], float), area, (x, y, w, hgt), truncated)
    return out


def surface_samples(prior: ObjectPrior, n: int = 24) -> np.ndarray:
    """Points (M, 3) on the known object's surface, object frame (upright, z up)."""
    ex = np.asarray(prior.half_extents, float)
    u = np.linspace(0, 2 * np.pi, n, endpoint=False)
    if prior.shape == "sphere":
        v = np.linspace(-np.pi / 2, np.pi / 2, n // 2)
        uu, vv = np.meshgrid(u, v)
        return ex[0] * np.column_stack([(np.cos(vv) * np.cos(uu)).ravel(), (np.cos(vv) * np.sin(uu)).ravel(), np.sin(vv).ravel()])
    if prior.shape in ("cylinder", "disc"):
        ring = np.column_stack([ex[0] * np.cos(u), ex[1] * np.sin(u)])
        return np.vstack([np.column_stack([ring, np.full(n, z)]) for z in (-ex[2], ex[2])])
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    return corners * ex


def predicted_silhouette(centre: np.ndarray, prior: ObjectPrior, K: np.ndarray, T: np.ndarray) -> np.ndarray | None:
    """The known object's silhouette at ``centre``: convex hull (N, 2) px of its projection, or None
    when part of it is behind the camera."""
    uv, depth = stereo.project(surface_samples(prior) + centre, K, T)
    if (depth <= 0).any():
        return None
    return cv2.convexHull(uv.astype(np.float32)).reshape(-1, 2)


def predicted_centroid(centre: np.ndarray, prior: ObjectPrior, K: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Centroid (x, y) of the known object's silhouette (:func:`predicted_silhouette`) at ``centre``."""
    hull = predicted_silhouette(centre, prior, K, T)
    if hull is None:
        return stereo.project(centre[None], K, T)[0][0]
    m = cv2.moments(hull)
    if m["m00"] <= 1e-9:
        return uv.mean(axis=0)
    return np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]])


def refine_centre(centre: np.ndarray, prior: ObjectPrior, *views: tuple[np.ndarray, np.ndarray, np.ndarray],
                  iterations: int = 3) -> np.ndarray:
    """Correct a triangulated silhouette centroid to the object's centre with the known model.

    Seen obliquely, a silhouette's centroid is not the projection of the centre (the top face
    adds area on one side). Each view's measured centroid is shifted by the model's predicted
    offset (projection of the centre minus predicted silhouette centroid) and the shifted
    points are triangulated again; views are (centroid, K, T_base_cam).
    """
    P = [stereo.projection_matrix(K, T) for _, K, T in views]
    for _ in range(iterations):
        corrected = []
        for (measured, K, T) in views:
            offset = stereo.project(centre[None], K, T)[0][0] - predicted_centroid(centre, prior, K, T)
            corrected.append(np.asarray(measured) + offset)
        centre = stereo.triangulate(corrected[0], corrected[1], P[0], P[1])[0]
    return centre


@dataclass(frozen=True)
class ObjectEstimate:
    """One object in the base frame: centre (m), size (m, extent along the object's x, y, z), confidence
    0..1, and whether both views saw the whole silhouette (``complete``, see the module docstring)."""

    object_id: str
    shape: str
    centre: np.ndarray
    size: np.ndarray
    confidence: float
    complete: bool = True


def locate_objects(
    left: tuple[np.ndarray, np.ndarray, np.ndarray],
    right: tuple[np.ndarray, np.ndarray, np.ndarray],
    priors: list[ObjectPrior],
) -> list[ObjectEstimate]:
    """Objects seen in both wide views, each view (rgb, K, T_base_cam): segmentation, then
    :func:`triangulate_objects`."""
    return triangulate_objects((segment_objects(left[0], priors), *left[1:]), (segment_objects(right[0], priors), *right[1:]), priors)


def triangulate_objects(
    left: tuple[dict[str, Silhouette], np.ndarray, np.ndarray],
    right: tuple[dict[str, Silhouette], np.ndarray, np.ndarray],
    priors: list[ObjectPrior],
    max_epipolar_px: float = 20.0,
    min_area_fraction: float = 0.85,
) -> list[ObjectEstimate]:
    """Objects seen in both views; each view is (its silhouettes by object id, K, T_base_cam).

    An estimate is complete when neither silhouette touches the image border and each has at
    least ``min_area_fraction`` of the area the model predicts at the estimated centre (a whole
    silhouette has 0.97–0.99 of it, the rest is antialiasing at the outline).

    The colour already pairs the two views' blobs; the epipolar distance only rejects a pair
    that cannot be one object. The bound is wide because the robot's own camera poses carry
    their calibration error: 1° per camera (robot_sim's error injection) moves a centroid
    about 10 px off its epipolar line.
    """
    (seen_l, K_l, T_l), (seen_r, K_r, T_r) = left, right
    F = stereo.fundamental_matrix(K_l, T_l, K_r, T_r)
    P_l, P_r = stereo.projection_matrix(K_l, T_l), stereo.projection_matrix(K_r, T_r)
    out = []
    for prior in priors:
        a, b = seen_l.get(prior.object_id), seen_r.get(prior.object_id)
        if a is None or b is None:
            continue
        epi = float(stereo.epipolar_distance(a.centroid, b.centroid, F))
        if epi > max_epipolar_px:
            continue
        centre = stereo.triangulate(a.centroid, b.centroid, P_l, P_r)[0]
        centre = refine_centre(centre, prior, (a.centroid, K_l, T_l), (b.centroid, K_r, T_r))
        size = 2 * prior.half_extents  # the colour names the catalog entry, and so its size
        agreement = min(a.area, b.area) / max(a.area, b.area)
        confidence = float(agreement * np.exp(-epi / max_epipolar_px))
        complete = not (a.truncated or b.truncated) and all(
            s.area >= min_area_fraction * predicted_area(centre, prior, K, T) for s, K, T in ((a, K_l, T_l), (b, K_r, T_r)))
        out.append(ObjectEstimate(prior.object_id, prior.shape, centre, size, confidence, complete))
    return out


def predicted_area(centre: np.ndarray, prior: ObjectPrior, K: np.ndarray, T: np.ndarray) -> float:
    """Area px² of the model's silhouette at ``centre`` (infinite when it reaches behind the camera)."""
    hull = predicted_silhouette(centre, prior, K, T)
    return float("inf") if hull is None else float(cv2.contourArea(hull))


def within_silhouette(seen: Silhouette, hull: np.ndarray, margin_px: float = 4.0) -> bool:
    """Whether the seen silhouette's bounding box lies inside the predicted hull's, grown by ``margin_px``."""
    x, y, w, h = seen.bbox
    lo, hi = hull.min(axis=0) - margin_px, hull.max(axis=0) + margin_px
    return bool(x >= lo[0] and y >= lo[1] and x + w - 1 <= hi[0] and y + h - 1 <= hi[1])


@dataclass
class ObjectMemory:
    """The last complete estimate of each object, kept while the views do not contradict it.

    :meth:`update` takes one set's estimates and the silhouettes and cameras of the two wide
    views and returns what the robot believes: complete estimates as they are; a remembered
    object (confidence scaled by ``remembered_confidence``) when it is seen only in part, in one
    view or in none, as long as every silhouette seen of it lies inside the remembered object's
    predicted silhouette grown by ``moved_m``; an object whose partial silhouette lies elsewhere
    has moved and is forgotten (and not reported) until seen whole again, and so is one that
    neither view shows for ``forget_after_unseen`` updates in a row, with no human hand in view,
    although it would lie wholly inside both images (it was taken away, or the scene was reset
    without it).

    While a hand is in view, a whole silhouette next to it is no better than the remembered one:
    a hand that hides less than the area test notices still shifts the centroid (measured in the
    lockstep grasps: 25 mm), so a complete estimate the remembered object explains (its
    silhouettes inside the remembered prediction) leaves the memory as it is. When the hands'
    positions are known (``hands``), only a hand within ``hand_reach_m`` of the object counts:
    a whole silhouette far from every hand replaces the remembered estimate, which so follows the
    calibration error of the head's current pose (measured over the service stack: the head turned
    by 25° as the robot's hand came, and an object remembered from before stood 13–25 mm off the
    wrist marker seen in the same views).
    """

    remembered_confidence: float = 0.5
    moved_m: float = 0.02
    """How far (m, at the object's depth) a silhouette may lie outside the remembered object's
    predicted one before the object counts as moved. The remembered centre is only as good as
    the camera poses it was triangulated with; the head's calibration error changes as the head
    turns (measured during the lockstep grasps: a remembered sphere's predicted silhouette 12 px,
    16 mm, beside the seen one after the workspace gaze had turned the head), and a hand grasping
    the object moves it by more."""
    forget_after_unseen: int = 5
    """About a second at the service's rate (objects every 5th set at 25 Hz); an arm passing in
    front hides an object from both eyes only for a moment."""
    hand_reach_m: float = 0.25
    """A hand (its palm, or the robot's wrist marker) nearer an object than this (m) may hide part
    of it: ARMAR-IIIb's fingertips reach 0.2 m from the wrist marker, a human hand's 0.2 m from the
    palm centre, and the objects are up to 6 cm across their centre."""

    def __post_init__(self) -> None:
        self.known: dict[str, ObjectEstimate] = {}
        self.unseen: dict[str, int] = {}

    def update(self, found: list[ObjectEstimate], priors: list[ObjectPrior],
               views: list[tuple[dict[str, Silhouette], np.ndarray, np.ndarray]],
               hand_in_view: bool = False, hands: np.ndarray | None = None) -> list[ObjectEstimate]:
        """``views``: per wide view (its silhouettes by object id, K, T_base_cam). While a hand
        (the demonstrator's or the robot's) is in view (``hand_in_view``) an object seen by neither
        eye is in it, not gone; ``hands`` (N, 3), base frame, are where the hands in view are, when
        all of them were located in these views (None: unknown, every object may be hidden)."""
        by_id = {o.object_id: o for o in found}
        out = []
        for prior in priors:
            estimate = by_id.get(prior.object_id)
            known = self.known.get(prior.object_id)
            near = hand_in_view and (hands is None or estimate is None or bool(
                len(hands) and np.linalg.norm(np.asarray(hands) - estimate.centre, axis=1).min() < self.hand_reach_m))
            explained = known is not None and near and not self._contradicted(known, prior, views, self.moved_m)
            if estimate is not None and estimate.complete and not explained:
                self.known[prior.object_id] = estimate
                self.unseen.pop(prior.object_id, None)
                out.append(estimate)
                continue
            if known is None:
                continue
            if not hand_in_view and self._missing(known, prior, views):
                self.unseen[prior.object_id] = self.unseen.get(prior.object_id, 0) + 1
            else:
                self.unseen.pop(prior.object_id, None)
            gone = self.unseen.get(prior.object_id, 0) >= self.forget_after_unseen
            if gone or self._contradicted(known, prior, views, self.moved_m):
                del self.known[prior.object_id]
                self.unseen.pop(prior.object_id, None)
                continue
            out.append(ObjectEstimate(known.object_id, known.shape, known.centre, known.size,
                                      known.confidence * self.remembered_confidence, complete=False))
        return self._displaced_forgotten(out, priors)

    def _displaced_forgotten(self, estimates: list[ObjectEstimate], priors: list[ObjectPrior]) -> list[ObjectEstimate]:
        """Forget every remembered object whose centre lies inside another object seen whole in these
        views (nearer than the smaller one's smallest half extent): two objects cannot stand in one
        place, so the remembered one was taken away and the seen one put there. (A scene reset in
        the demo parked the large cylinder and put the medium one on its spot; the hand came into view
        before the large one could count as missing, and the learner took the remembered large
        cylinder, 13 mm nearer the hand, for the demonstrated object.)"""
        half = {p.object_id: float(np.min(p.half_extents)) for p in priors}
        seen = [e for e in estimates if e.complete]
        kept = []
        for e in estimates:
            if not e.complete and any(
                    o.object_id != e.object_id
                    and np.linalg.norm(o.centre - e.centre) < min(half.get(o.object_id, 0.0), half.get(e.object_id, 0.0))
                    for o in seen):
                self.known.pop(e.object_id, None)
                self.unseen.pop(e.object_id, None)
                continue
            kept.append(e)
        return kept

    @staticmethod
    def _missing(known: ObjectEstimate, prior: ObjectPrior,
                 views: list[tuple[dict[str, Silhouette], np.ndarray, np.ndarray]]) -> bool:
        """No view shows any of the object, and each would show all of it (its predicted silhouette
        inside the image, whose size the principal point at its centre gives)."""
        for seen, K, T in views:
            if known.object_id in seen:
                return False
            hull = predicted_silhouette(known.centre, prior, K, T)
            if hull is None or hull.min() < 0 or (hull.max(axis=0) >= 2 * K[:2, 2]).any():
                return False
        return len(views) == 2

    @staticmethod
    def _contradicted(known: ObjectEstimate, prior: ObjectPrior,
                      views: list[tuple[dict[str, Silhouette], np.ndarray, np.ndarray]], moved_m: float) -> bool:
        """Whether a view shows the object outside its remembered place by more than ``moved_m``
        (the margin in pixels: focal length × ``moved_m`` / depth)."""
        for seen, K, T in views:
            silhouette = seen.get(known.object_id)
            if silhouette is None:
                continue
            hull = predicted_silhouette(known.centre, prior, K, T)
            if hull is None:
                return True
            depth = float((known.centre - T[:3, 3]) @ T[:3, 2])
            if not within_silhouette(silhouette, hull, margin_px=float(K[0, 0]) * moved_m / max(depth, 0.05)):
                return True
        return False
