"""Objects by colour in the wide views (DESIGN §4 Object knowledge, thesis §8.5).

The robot knows its objects (the catalog of ``grasp.objects``): shape, size and one
saturated colour each. Each wide image is segmented by hue against the catalog colours;
the silhouette centroids of an object in the two views are triangulated (the silhouette
centroid of a convex object projects close to its centre, unlike a surface point), and its
extent along the base axes is measured from the silhouette's width and height at the
triangulated depth.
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
    """An object's pixels in one view: centroid (x, y), area px², bounding box (x, y, w, h)."""

    centroid: np.ndarray
    area: float
    bbox: tuple[int, int, int, int]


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
        out[prior.object_id] = Silhouette(np.asarray(centroids[best], float), area, (x, y, w, hgt))
    return out


@dataclass(frozen=True)
class ObjectEstimate:
    """One object in the base frame: centre (m), size (m, extent along base x, y, z), confidence 0..1."""

    object_id: str
    shape: str
    centre: np.ndarray
    size: np.ndarray
    confidence: float


def locate_objects(
    left: tuple[np.ndarray, np.ndarray, np.ndarray],
    right: tuple[np.ndarray, np.ndarray, np.ndarray],
    priors: list[ObjectPrior],
    max_epipolar_px: float = 4.0,
) -> list[ObjectEstimate]:
    """Objects seen in both views; each view is (rgb, K, T_base_cam)."""
    (rgb_l, K_l, T_l), (rgb_r, K_r, T_r) = left, right
    seen_l = segment_objects(rgb_l, priors)
    seen_r = segment_objects(rgb_r, priors)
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
        size = np.zeros(3)
        for sil, K, T in ((a, K_l, T_l), (b, K_r, T_r)):
            depth = float(((centre - T[:3, 3]) @ T[:3, :3])[2])
            extent_cam = np.array([sil.bbox[2] / K[0, 0], sil.bbox[3] / K[1, 1], 0.0]) * depth
            size += np.abs(T[:3, :3]) @ extent_cam / 2  # camera x, y extents along the base axes
        # the extent along the viewing direction is not visible: take the known model's
        depth_axis = int(np.argmax(np.abs(T_l[:3, 2])))
        size[depth_axis] = 2 * prior.half_extents[1 if prior.shape == "box" else 0]
        agreement = min(a.area, b.area) / max(a.area, b.area)
        confidence = float(agreement * np.exp(-epi / max_epipolar_px))
        out.append(ObjectEstimate(prior.object_id, prior.shape, centre, size, confidence))
    return out
