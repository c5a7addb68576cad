"""Online calibration of the stereo vergence from objects of known size.

ARMAR-IIIb turns each eye on its own pan joint (reference §1.3), so the robot's belief of where
its right camera looks against the left one comes from two encoders. An offset between them (the
simulator's error injection draws σ = 1° for every joint) turns the believed right view by that
angle about its vertical axis: the epipolar geometry hardly changes (the error runs along the
horizontal epipolar lines), but the disparity does, and with a 9 cm baseline the disparity angle
at 0.7 m is only 7.4°: a 1.4° vergence error moves every triangulated point by a fifth of its
depth (measured: a sphere on the table 0.3 m off). Objects the robot knows tell the depth
another way: a silhouette's area falls with the square of the distance. For each object seen whole
in both wide views, :func:`vergence_error` finds the turn of the right eye's cameras that makes
the triangulated object's predicted silhouettes as large as the seen ones; :class:`VergenceCalibration`
keeps the median of the recent findings and turns the right eye's frames by it.

The encoders are noisy as well (robot_sim draws σ = 0.05° per joint and reading), and the same
amplification makes that noise a depth jitter: the two eye readings of one camera set turn the
right view against the left by 0.07° (σ), which moves every point triangulated from that set by
about 1 % of its depth along the view (measured over the service stack: 8 mm at 0.8 m, from one
set to the next, object and wrist marker alike). An object remembered from one set and the
marker seen in another then differ by two such draws. While the eyes hold still (the gaze holds
its target as the robot's hand arrives), :class:`EyePoseFilter` averages the right eye's pose in
the left eye's frame over the sets, and starts again from the reading when the eyes turn by more
than the noise explains.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from proto import CameraFrame
from services.perception import stereo
from services.perception.objects import ObjectPrior, Silhouette, predicted_area

SIZE_CUE_SHAPES = ("sphere", "cylinder", "disc", "box")
"""Shapes whose known size tells the depth. A sphere's, a cylinder's and a disc's silhouette (upright
on the table) does not depend on the object's turn about the vertical; a box's does, and the robot's
model of a box is the catalog box standing square to the robot (``objects.surface_samples``), as the
scenes place it and as the completeness test of ``objects.triangulate_objects`` assumes already. A
box turned by θ gives a finding off by what its area change moves the depth (half the log area):
at the default place its predicted area changes by under 1 % up to 20°, by −4 % at 30° and −11 %
at 45°, depth +0.5, +2 and +6 % (the outline's proportions would tell the turn, but not apart
from the head's own calibration error, which rolls the believed views by a degree: their log
width/height ratio 0.07 from the model's for the square box). Without the box as a cue, a box alone on the table with the wrist
marker out of view had no size cue at all, stayed 5–12 cm off in depth and its silhouettes
0.70–0.75 of the area predicted there: never complete, never reported (four of the 57 lockstep
grasps)."""
AREA_FILL = 0.98
"""A whole silhouette covers 0.97–0.99 of the model's predicted area (antialiasing at the outline)."""
MAX_ERROR_RAD = np.radians(4.0)
HAND_MARGIN = 0.25
"""Skin within this fraction of an object silhouette's size around its bounding box may hide part
of the object: a hand wrapped round the cylinder hid a part of it the seen area could not tell
from distance, and the findings of a second (0.65°, no encoder error) moved the hand and the
fingertips 70–150 mm off for the rest of the demonstration."""


def near_skin(silhouette: Silhouette, skin: np.ndarray | None) -> bool:
    """Whether the view's skin mask (None: no hand seen) has skin within :data:`HAND_MARGIN` of the
    silhouette's bounding box."""
    if skin is None:
        return False
    x, y, w, h = silhouette.bbox
    mx, my = int(np.ceil(HAND_MARGIN * w)), int(np.ceil(HAND_MARGIN * h))
    return bool(skin[max(y - my, 0):y + h + my, max(x - mx, 0):x + w + mx].any())


def turned(T_base_cam: np.ndarray, angle_rad: float) -> np.ndarray:
    """The camera pose turned by ``angle_rad`` about its own vertical (OpenCV y) axis."""
    T = np.array(T_base_cam, float)
    T[:3, :3] = T[:3, :3] @ Rotation.from_rotvec([0.0, angle_rad, 0.0]).as_matrix()
    return T


def vergence_error(left: tuple[Silhouette, np.ndarray, np.ndarray], right: tuple[Silhouette, np.ndarray, np.ndarray],
                   prior: ObjectPrior) -> float | None:
    """The turn (rad) of the right camera about its vertical axis that makes the object triangulated
    from the two silhouette centroids predict the seen silhouette areas (both views, in the
    log-area sense); None when no turn within ±:data:`MAX_ERROR_RAD` does. Views are
    (silhouette, K, T_base_cam)."""
    (a, K_l, T_l), (b, K_r, T_r) = left, right
    P_l = stereo.projection_matrix(K_l, T_l)

    def log_area_excess(angle: float) -> float:
        T = turned(T_r, angle)
        centre = stereo.triangulate(a.centroid, b.centroid, P_l, stereo.projection_matrix(K_r, T))[0]
        predicted = [predicted_area(centre, prior, K_l, T_l), predicted_area(centre, prior, K_r, T)]
        if not all(np.isfinite(p) and p > 0 for p in predicted):
            return np.inf
        return float(np.log(a.area / (AREA_FILL * predicted[0])) + np.log(b.area / (AREA_FILL * predicted[1])))

    lo, hi = log_area_excess(-MAX_ERROR_RAD), log_area_excess(MAX_ERROR_RAD)
    if not (np.isfinite(lo) and np.isfinite(hi)) or np.sign(lo) == np.sign(hi):
        return None
    return float(brentq(log_area_excess, -MAX_ERROR_RAD, MAX_ERROR_RAD, xtol=1e-5))


@dataclass
class VergenceCalibration:
    """The right eye's pan correction (rad): the median of the last ``window`` findings of
    :func:`vergence_error` (0 before the first)."""

    window: int = 40
    settled_after: int = 10
    """Findings after which the correction counts as settled (:attr:`settled`): the median of
    fewer swings by a degree from one finding to the next (a sphere's first estimates 0.3 m off)."""

    def __post_init__(self) -> None:
        self.findings: deque[float] = deque(maxlen=self.window)

    @property
    def settled(self) -> bool:
        return len(self.findings) >= self.settled_after

    @property
    def correction_rad(self) -> float:
        return float(np.median(self.findings)) if self.findings else 0.0

    def reset(self) -> None:
        self.findings.clear()

    def observe(self, silhouettes: tuple[dict[str, Silhouette], dict[str, Silhouette]],
                left: CameraFrame, right: CameraFrame, priors: list[ObjectPrior],
                skin: tuple[np.ndarray | None, np.ndarray | None] = (None, None)) -> None:
        """Add the findings of one pair of wide views (their silhouettes by object id; ``right`` as
        the robot believes it, uncorrected): every object of a size-cue shape seen whole in both,
        with no skin (the views' skin masks ``skin``, None where no hand is seen) near it
        (:func:`near_skin`)."""
        for prior in priors:
            a, b = silhouettes[0].get(prior.object_id), silhouettes[1].get(prior.object_id)
            if prior.shape not in SIZE_CUE_SHAPES or a is None or b is None or a.truncated or b.truncated:
                continue
            if near_skin(a, skin[0]) or near_skin(b, skin[1]):
                continue
            error = vergence_error((a, left.K, left.T_base_cam), (b, right.K, right.T_base_cam), prior)
            if error is not None:
                self.findings.append(error)

    def correct(self, frames: dict[str, CameraFrame]) -> dict[str, CameraFrame]:
        """``frames`` with the right eye's cameras turned by :attr:`correction_rad`."""
        angle = self.correction_rad
        if angle == 0.0:
            return frames
        return {name: replace(f, T_base_cam=turned(f.T_base_cam, angle)) if name.startswith("right_") else f
                for name, f in frames.items()}


def relative_pose_vector(T_left: np.ndarray, T_right: np.ndarray) -> np.ndarray:
    """The right camera's pose in the left camera's frame as (rotation vector rad, translation m), (6,)."""
    T = np.linalg.inv(T_left) @ T_right
    return np.concatenate([Rotation.from_matrix(T[:3, :3]).as_rotvec(), T[:3, 3]])


def right_pose_from(T_left: np.ndarray, relative: np.ndarray) -> np.ndarray:
    """The right camera's pose (camera → base) from the left one's and :func:`relative_pose_vector`."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(relative[:3]).as_matrix()
    T[:3, 3] = relative[3:]
    return np.asarray(T_left, float) @ T


@dataclass
class EyePoseFilter:
    """Smooths the right eye's camera poses relative to the left eye's while the eyes hold still.

    Per camera kind (``wide``, ``foveal``), the relative pose (:func:`relative_pose_vector`) is the
    mean of the readings since the eyes last moved, at most the last ``window`` sets: the jitter of
    a still pose falls to a third. A reading whose rotation lies farther than ``reset_rad`` (two σ
    of the reading noise) from that mean, or its translation farther than ``reset_m``, means the
    eyes turn (or the cameras are others): the mean starts again from it, so a turning eye is taken
    as read (a filter that lagged by 0.3° would move the triangulated points by 4 % of their depth).
    Eyes that verge slowly, by less than that per set (following a hand that moves in depth, about
    0.01° a set), drift under the mean: where the readings' least-squares line has a slope more
    than ``drift_t`` standard errors from zero, the pose is the line's value at the newest reading
    (the mean lagged by up to 0.06°, which made the thesis's translation sequence's triangulated
    fingertips 5.5 mm off instead of 3.8).
    """

    window: int = 12
    reset_rad: float = np.radians(0.15)
    reset_m: float = 0.001
    """An eye turning by 0.15° moves its camera, 2 cm before the pan axis, by 0.05 mm."""
    drift_t: float = 3.0
    readings: dict[str, deque] = field(default_factory=dict)
    """Per camera kind: the relative poses read since the eyes last moved."""

    def reset(self) -> None:
        self.readings.clear()

    def smooth(self, frames: dict[str, CameraFrame]) -> dict[str, CameraFrame]:
        """``frames`` with each right camera's pose replaced by the left one's composed with the
        smoothed relative pose (kinds with both eyes only)."""
        out = dict(frames)
        for kind in ("wide", "foveal"):
            left, right = frames.get(f"left_{kind}"), frames.get(f"right_{kind}")
            if left is None or right is None:
                continue
            reading = relative_pose_vector(left.T_base_cam, right.T_base_cam)
            kept = self.readings.setdefault(kind, deque(maxlen=self.window))
            if kept:
                change = reading - np.mean(kept, axis=0)
                if np.linalg.norm(change[:3]) > self.reset_rad or np.linalg.norm(change[3:]) > self.reset_m:
                    kept.clear()
            kept.append(reading)
            if len(kept) > 1:
                out[f"right_{kind}"] = replace(right, T_base_cam=right_pose_from(left.T_base_cam, self._smoothed(kept)))
        return out

    def _smoothed(self, kept: deque) -> np.ndarray:
        """The mean of the ``kept`` readings (n, 6); in each component whose least-squares line over
        the sets has a slope beyond ``drift_t`` standard errors (the eyes drift), the line at the
        newest reading."""
        y = np.array(kept)
        n = len(y)
        mean = y.mean(axis=0)
        if n < 3:
            return mean
        x = np.arange(n) - (n - 1) / 2
        sxx = float(x @ x)
        slope = x @ (y - mean) / sxx
        residual = y - mean - np.outer(x, slope)
        standard_error = np.sqrt((residual**2).sum(axis=0) / (n - 2) / sxx)
        drifting = np.abs(slope) > np.maximum(self.drift_t * standard_error, 1e-12)
        return mean + np.where(drifting, slope, 0.0) * x[-1]
