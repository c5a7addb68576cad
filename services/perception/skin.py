"""Colour segmentation: skin (thesis §5.3.4, §5.3.5 feature extraction) and single-colour blobs.

Skin is classified in HSV: an orange hue band with moderate saturation and a brightness
floor, which separates skin from the grey table, the saturated catalog colours and the
red wrist marker. Morphological opening and closing then remove speckle and fill holes,
"to produce a uniform region" as §5.3.5 asks.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class SkinModel:
    """HSV bounds of skin (OpenCV units: hue 0..180, saturation and value 0..255)."""

    hue_min: int = 3
    hue_max: int = 28
    sat_min: int = 45
    sat_max: int = 175
    val_min: int = 60


def skin_mask(rgb: np.ndarray, model: SkinModel = SkinModel(), open_px: int = 3, close_px: int = 5) -> np.ndarray:
    """Binary skin mask (uint8 0/255) of an RGB image after opening and closing."""
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    lower = np.array([model.hue_min, model.sat_min, model.val_min], np.uint8)
    upper = np.array([model.hue_max, model.sat_max, 255], np.uint8)
    mask = cv2.inRange(hsv, lower, upper)
    return clean_mask(mask, open_px, close_px)


def clean_mask(mask: np.ndarray, open_px: int = 3, close_px: int = 5) -> np.ndarray:
    """Opening (removes speckle smaller than ``open_px``) then closing (fills gaps up to ``close_px``)."""
    if open_px > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (open_px, open_px)))
    if close_px > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (close_px, close_px)))
    return mask


def colour_mask(rgb: np.ndarray, rgb_ref: tuple[float, float, float], hue_tol_deg: float = 10.0, sat_min: int = 110, val_min: int = 40) -> np.ndarray:
    """Mask of pixels with the hue of the saturated reference colour ``rgb_ref`` (components 0..1)."""
    ref = np.uint8([[np.clip(np.asarray(rgb_ref) * 255, 0, 255)]])
    ref_hue = int(cv2.cvtColor(ref, cv2.COLOR_RGB2HSV)[0, 0, 0])
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    diff = np.abs(hsv[..., 0].astype(np.int16) - ref_hue)
    diff = np.minimum(diff, 180 - diff)
    tol = hue_tol_deg / 2.0  # OpenCV hue is degrees / 2
    mask = (diff <= tol) & (hsv[..., 1] >= sat_min) & (hsv[..., 2] >= val_min)
    return clean_mask(mask.astype(np.uint8) * 255, 3, 3)


@dataclass(frozen=True)
class Blob:
    """A connected region: centroid (u, v) px, area px², bounding box (x, y, w, h) and its label mask."""

    centroid: np.ndarray
    area: float
    bbox: tuple[int, int, int, int]
    mask: np.ndarray


def blobs(mask: np.ndarray, min_area: float = 30.0, max_blobs: int = 8) -> list[Blob]:
    """Connected components of ``mask`` larger than ``min_area``, largest first."""
    n, labels, stats, centroids = cv2.connectedComponentsWithStats((mask > 0).astype(np.uint8), connectivity=8)
    order = sorted(range(1, n), key=lambda i: -stats[i, cv2.CC_STAT_AREA])
    out = []
    for i in order[:max_blobs]:
        area = float(stats[i, cv2.CC_STAT_AREA])
        if area < min_area:
            break
        x, y, w, h = (int(stats[i, k]) for k in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP, cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT))
        out.append(Blob(np.asarray(centroids[i], float), area, (x, y, w, h), labels == i))
    return out
