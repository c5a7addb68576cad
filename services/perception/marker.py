"""The robot's red wrist marker balls (DESIGN §5 robot_sim; the executor servos on them).

Red blobs are found in every view that sees them; blobs of the two eyes of one camera kind
are paired by the epipolar constraint and triangulated; the small perspective offset
between a ball's silhouette centroid and its centre's projection is corrected with the
ball's known radius (:func:`objects.refine_centre`). The ball's position comes from the wide
views whenever they pair it, the foveal pair only standing in when they do not: the executor's
servo compares the marker with the object, which is seen in the wide views only, and the common
calibration error cancels in that difference only for points seen by the same cameras (measured
with robot_sim's error injection, encoder offsets 1° and the head's 5 mm / 1°, after the vergence
calibration: an object–marker offset 11 cm long 3–13 mm wrong from the wide views, 6–21 mm
with the marker from the foveal ones). Which wrist a ball belongs to is decided by the robot's own
kinematics when the arm joints' readings are known (:class:`WristKinematics`: the ball goes to the
wrist whose marker the readings put nearest it); without them in the base frame, the right wrist at
x > 0 (the robot's right), the left at x < 0. (The sign alone fails where the right hand reaches to
the middle of the table: a box's thumb-4-finger grasp turned by 90° brings the right marker to
x = 1–2 cm, and the head's calibration error put it at x = −2 cm, taken for the left marker in every
set of the approach, which aborted as "perception lost the hand marker".)
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from services.perception import stereo
from services.perception.objects import ObjectPrior, Silhouette, refine_centre, segment_objects
from services.perception.skin import clean_mask

MARKER_HUE_TOL = 5
"""OpenCV hue units around 0 (red)."""
MARKER_RADIUS_M = 0.025
"""Radius of the robot's wrist marker balls (the robot's own model)."""
MARKER_PRIOR = ObjectPrior("marker", "sphere", (1.0, 0.0, 0.0), np.full(3, MARKER_RADIUS_M))


def red_blobs(rgb: np.ndarray, sat_min: int = 170, val_min: int = 60, min_area: float = 12.0, max_blobs: int = 4) -> list[tuple[np.ndarray, float]]:
    """Centres (x, y) and areas of saturated red blobs, largest first.

    A whole ball's centre is its blob's centroid; a ball partly hidden (by its own wrist) keeps
    the centre of its smallest enclosing circle; a ball cut by the image border is left out.
    """
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    h = hsv[..., 0]
    red = ((h <= MARKER_HUE_TOL) | (h >= 180 - MARKER_HUE_TOL)) & (hsv[..., 1] >= sat_min) & (hsv[..., 2] >= val_min)
    mask = clean_mask(red.astype(np.uint8) * 255, 3, 3)
    n, labels, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    found = []
    for i in range(1, n):
        area = float(stats[i, cv2.CC_STAT_AREA])
        x, y, w, h = (int(stats[i, k]) for k in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP, cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT))
        if area < min_area or x == 0 or y == 0 or x + w >= mask.shape[1] or y + h >= mask.shape[0]:
            continue  # too small, or cut by the image border
        centre = np.asarray(centroids[i], float)
        contours, _ = cv2.findContours((labels == i).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        (cx, cy), radius = cv2.minEnclosingCircle(np.vstack(contours))
        if area < 0.85 * np.pi * radius**2:  # partly hidden: the enclosing circle keeps the ball's centre
            centre = np.array([cx, cy])
        found.append((centre, area))
    return sorted(found, key=lambda b: -b[1])[:max_blobs]


WHOLE_BALL_FILL = 0.9
"""A whole ball's silhouette fills 0.94–0.98 of the circle about its bounding box (perspective
stretches it a little off the optical axis); one a finger or the wrist hides in part fills less."""


def whole_marker(rgb: np.ndarray) -> Silhouette | None:
    """The marker ball's silhouette (:data:`MARKER_PRIOR`) when it is the only red blob in view and
    whole: not cut by the border and filling :data:`WHOLE_BALL_FILL` of its bounding circle. A ball
    of known size is a size cue like the catalog objects (:mod:`services.perception.vergence`)."""
    if len(red_blobs(rgb)) != 1:
        return None
    seen = segment_objects(rgb, [MARKER_PRIOR]).get(MARKER_PRIOR.object_id)
    if seen is None or seen.truncated:
        return None
    _, _, w, h = seen.bbox
    return seen if seen.area >= WHOLE_BALL_FILL * np.pi * (max(w, h) / 2) ** 2 else None


@dataclass(frozen=True)
class MarkerEstimate:
    """One marker ball: side, centre (m, base), pixels per view name, confidence 0..1."""

    side: str
    position: np.ndarray
    uv: dict[str, np.ndarray]
    confidence: float


View = tuple[np.ndarray, np.ndarray, np.ndarray]
"""(rgb, K, T_base_cam)"""


class WristKinematics:
    """Where the robot's joint readings put its wrist marker balls (base frame, m), from the robot's
    model (the simulator's MJCF, as for the executor's IK and :class:`~services.perception.head_tilt.HeadTilt`)."""

    def __init__(self) -> None:
        from services.robot_sim import model as robot_model

        self.base_pose = robot_model.base_pose
        self.model = robot_model.load_model()
        self.data = mujoco.MjData(self.model)
        self.sites = {side: self.model.site(name).id for side, name in robot_model.MARKER_SITES.items()}
        self.chains: dict[str, dict[str, int]] = {}
        """Per side, the joints (name → qpos address) between the world and the marker's body."""
        for side, site in self.sites.items():
            chain, body = {}, int(self.model.site_bodyid[site])
            while body > 0:
                for j in range(self.model.body_jntadr[body], self.model.body_jntadr[body] + self.model.body_jntnum[body]):
                    chain[self.model.joint(j).name] = int(self.model.jnt_qposadr[j])
                body = int(self.model.body_parentid[body])
            self.chains[side] = chain

    def markers(self, joints: Mapping[str, float]) -> dict[str, np.ndarray]:
        """Side → the marker ball's centre (base frame) for the joint readings ``joints`` (name →
        rad or m), for each side whose joints are all read."""
        sides = [side for side, chain in self.chains.items() if all(name in joints for name in chain)]
        for side in sides:
            for name, address in self.chains[side].items():
                self.data.qpos[address] = joints[name]
        if not sides:
            return {}
        mujoco.mj_kinematics(self.model, self.data)
        T_base = np.linalg.inv(self.base_pose(self.data))
        return {side: T_base[:3, :3] @ self.data.site_xpos[self.sites[side]] + T_base[:3, 3] for side in sides}


def locate_markers(views: dict[str, View], max_epipolar_px: float = 3.0,
                   expected: Mapping[str, np.ndarray] | None = None) -> list[MarkerEstimate]:
    """Markers from views named ``{eye}_{kind}``; pairs are formed per camera kind. ``expected``
    (side → where the kinematics put that wrist's ball, base frame, :class:`WristKinematics`)
    decides which wrist a ball is; without it the sign of x does."""
    detections = {name: red_blobs(rgb) for name, (rgb, _, _) in views.items()}
    candidates: list[tuple[np.ndarray, dict[str, np.ndarray], float]] = []
    for kind in ("wide", "foveal"):
        left, right = f"left_{kind}", f"right_{kind}"
        if left not in views or right not in views:
            continue
        (_, K_l, T_l), (_, K_r, T_r) = views[left], views[right]
        uv_l = np.array([c for c, _ in detections[left]]).reshape(-1, 2)
        uv_r = np.array([c for c, _ in detections[right]]).reshape(-1, 2)
        F = stereo.fundamental_matrix(K_l, T_l, K_r, T_r)
        P_l, P_r = stereo.projection_matrix(K_l, T_l), stereo.projection_matrix(K_r, T_r)
        for i, j in stereo.match_epipolar(uv_l, uv_r, F, max_epipolar_px):
            point = stereo.triangulate(uv_l[i], uv_r[j], P_l, P_r)[0]
            point = refine_centre(point, MARKER_PRIOR, (uv_l[i], K_l, T_l), (uv_r[j], K_r, T_r))
            depth_ok = all(((point - T[:3, 3]) @ T[:3, :3])[2] > 0.05 for T in (T_l, T_r))
            if depth_ok:
                epi = float(stereo.epipolar_distance(uv_l[i], uv_r[j], F))
                candidates.append((point, {left: uv_l[i], right: uv_r[j]}, float(np.exp(-epi / max_epipolar_px)), kind))
    clusters: list[list] = []
    """The observations of one ball (within 5 cm of the most confident one left), wide and foveal."""
    remaining = sorted(candidates, key=lambda c: -c[2])
    while remaining:
        anchor = remaining[0][0]
        clusters.append([c for c in remaining if np.linalg.norm(c[0] - anchor) < 0.05])
        remaining = [c for c in remaining if np.linalg.norm(c[0] - anchor) >= 0.05]

    def distance(cluster: list, side: str) -> float:
        return float(np.linalg.norm(cluster[0][0] - np.asarray(expected[side], float)))

    out: list[MarkerEstimate] = []
    for side, sign in (("right", 1.0), ("left", -1.0)):
        if expected is not None and side in expected:
            # the balls nearer this wrist's kinematic marker than any other's, nearest first
            mine = sorted((c for c in clusters if min(expected, key=lambda s: distance(c, s)) == side),
                          key=lambda c: distance(c, side))
        else:
            mine = [c for c in clusters if np.sign(c[0][0][0]) == sign]
        if not mine:
            continue
        same = mine[0]  # its pixels in all views, its position from the wide pair
        uv = {k: v for c in same for k, v in c[1].items()}
        position = max((c for c in same if c[3] == "wide"), default=max(same, key=lambda c: c[2]), key=lambda c: c[2])[0]
        out.append(MarkerEstimate(side, position, uv, max(c[2] for c in same)))
    return out
