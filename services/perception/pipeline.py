"""The whole perception step on one camera set, without zenoh (the service is a thin layer on it).

:class:`Perception` takes the frames of one camera set (any subset of the four cameras)
and returns the tracks of DESIGN §4 in the robot base frame: the demonstrator's hand from
the wide views (:mod:`.hand`), the five fingertips from the foveal views
(:mod:`.fingertips`, one tracker per view, then per-finger epipolar matching and
triangulation), the catalog objects (:mod:`.objects`) and the wrist markers
(:mod:`.marker`), plus the gaze target. A missing or unusable view only makes the tracks
that need it lost; nothing here raises on image content.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import linear_sum_assignment

from proto import CameraFrame, FingertipTrack, HandTrack, MarkerTrack, ObjectTrack
from services.perception import stereo
from services.perception.ar2 import FingertipMotionModel
from services.perception.fingertips import CameraMotion, FingertipTracker, TrackerConfig, ViewEstimate
from services.perception.hand import HandParticleFilter, observe_hand
from services.perception.head_tilt import HeadTilt
from services.perception.edges import multiscale_edges
from services.perception.marker import MARKER_PRIOR, WristKinematics, locate_markers, whole_marker
from services.perception.meanshift import mean_shift
from services.perception.objects import ObjectMemory, ObjectPrior, Silhouette, segment_objects, triangulate_objects
from services.perception.vergence import EyePoseFilter, VergenceCalibration

log = logging.getLogger("services.perception")

EYES = ("left", "right")
LABEL_MISMATCH_PX = 25.0
"""Extra cost (px) of pairing fingertips with different labels in the two views."""
HAND_DEPTH_RANGE_M = (0.1, 2.5)
"""A triangulated hand outside this depth range of both wide cameras comes from nearly parallel rays
through two different image points (a few such points, metres off, made the mean hand error)."""
HAND_SEARCH_M = 0.08
"""Half the depth range (m) searched for the wide views' silhouette match, around the triangulated
and around the last hand position (a hand moves a few centimetres between camera sets)."""
MAX_FINGERTIP_TO_HAND_M = 0.25
"""A fingertip lies within a hand length (0.16–0.21 m) of the palm centre: a triangulated point
farther from the tracked hand pairs two image points that are not this fingertip."""
VIEWS_DISAGREE_PX = 24.0
"""Epipolar distance (px, 4 × the matching tolerance) beyond which the two views' estimates of one
finger are not the same point: at least one of them is on another part of the hand (as the hand
closes, fingertips hidden behind the object were tracked 50–300 px off on knuckles and neighbour
fingers), and neither view can tell which, so the finger is lost in both."""
MAX_GAZE_OFFSET_M = 0.2
"""The fingertips' mean lies within a hand length (0.16–0.21 m) of the palm centre."""
HAND_MAX_SPEED_M_S = 1.5
HAND_JUMP_MARGIN_M = 0.05
"""A triangulated hand farther from the last one than a human hand moves in the time between
(reaches peak at about 1.5 m/s) plus this margin (the palm cue's error) pairs two image points that
are not this hand: near the object the stereo palm jumped 0.9 m for two sets, and the gaze, sent
there, lost the hand from the foveal views for good."""
GAZE_FORGET_AFTER_SETS = 10
"""Camera sets (0.4 s) without a human hand before the gaze forgets the fingertips' offsets from it."""
WORKSPACE_GAZE_AFTER_SETS = 25
"""Camera sets (1 s at 25 Hz) without a human hand before the gaze turns to the robot's own
workspace (:meth:`Perception._workspace_target`); a hand lost for a moment keeps the gaze."""
MARKER_PULL_MAX_M = 0.1
"""The robot's workspace gaze looks at the object nearest its wrist marker, moved towards the
marker by half their distance, at most this far: the object stays in view while the hand is far,
and both are in view as it arrives."""
GAZE_HOLD_M = 0.35
"""Once the robot's wrist marker comes this near (m) the object it reaches for, the workspace gaze
holds its target until the grasp ends: the head's calibration error changes as it turns (after the
IMU's tilt correction, by millimetres per degree of head turn, measured over the service stack),
and the object, which the hand then begins to hide, is remembered from the views before
(:attr:`ObjectMemory.hand_reach_m`, 0.25 m), so the marker at the close must be seen by the head
in the same pose. The 10 cm between the two distances give the head time to settle."""


@dataclass
class PerceptionConfig:
    handedness: str = "right"
    epipolar_tol_px: float = 6.0
    objects_every: int = 5
    """Objects are static between grasps: segment them every n-th camera set."""
    initial_gaze_lift_m: float = 0.07
    """Until the fingertips are tracked, the gaze aims this far above the palm centre (base z), at
    the middle of the open, upright hand of the initialisation (§5.3.5): aimed at the palm centre,
    a foveal view cuts the fingertips off (palm centre to middle fingertip 0.13–0.16 m, against a
    half-height of 0.15 m at a metre)."""
    tracker: TrackerConfig = field(default_factory=TrackerConfig)


@dataclass
class PerceptionResult:
    """The messages of one camera set (stamps set) and the gaze target (base frame) or None."""

    hand: HandTrack
    fingertips: FingertipTrack
    objects: ObjectTrack | None
    markers: list[MarkerTrack]
    gaze_target: np.ndarray | None
    views: dict[str, ViewEstimate]


def warm_up() -> float:
    """Compile the fingertip tracker's numba kernels (edge scale selection, mean shift) on a small
    disc and return the wall time it took (s): about 2 s on a fresh install, milliseconds from
    numba's cache. The service calls it at start so its first camera set does not stall."""
    t0 = time.perf_counter()
    yy, xx = np.mgrid[0:48, 0:48]
    disc = np.where((xx - 24.0) ** 2 + (yy - 24.0) ** 2 < 100.0, 200, 40).astype(np.uint8)
    multiscale_edges(disc)
    mean_shift(np.exp(-((xx - 24.0) ** 2 + (yy - 24.0) ** 2) / 18.0), np.array([[22.0, 25.0]]), np.array([3.0]))
    return time.perf_counter() - t0


def usable(frame: CameraFrame | None) -> bool:
    """A frame with an RGB image of at least 16×16 that is neither all black nor all saturated."""
    if frame is None:
        return False
    image = frame.image
    if image.ndim != 3 or image.shape[2] != 3 or image.shape[0] < 16 or image.shape[1] < 16:
        return False
    sample = image[::8, ::8]
    return bool(sample.max() > 8 and sample.min() < 247)


def stereo_unconfirmed(left: ViewEstimate, right: ViewEstimate, camera_left: tuple[np.ndarray, np.ndarray],
                       camera_right: tuple[np.ndarray, np.ndarray], hand: np.ndarray | None = None) -> np.ndarray:
    """The fingers (5,) bool that the foveal stereo pair does not confirm, to be lost in both views
    (§5.3.5 loss detection; one view cannot tell a knuckle from a fingertip): a finger one view
    tracks and the other does not (unconfirmed, it was as often on a knuckle or a neighbour finger
    as on its fingertip hidden in the other view), and a finger the two track at points that are not
    one fingertip: farther apart than :data:`VIEWS_DISAGREE_PX` from each other's epipolar line, or
    meeting behind a camera or farther than :data:`MAX_FINGERTIP_TO_HAND_M` from the tracked
    ``hand`` (base frame). ``camera_*`` are (K, T_base_cam) of the two foveal views."""
    (K_l, T_l), (K_r, T_r) = camera_left, camera_right
    both = ~left.lost & ~right.lost
    F = stereo.fundamental_matrix(K_l, T_l, K_r, T_r)
    wrong = left.lost | right.lost
    wrong |= both & (stereo.epipolar_distance(left.uv, right.uv, F) > VIEWS_DISAGREE_PX)
    points = stereo.triangulate(left.uv, right.uv, stereo.projection_matrix(K_l, T_l), stereo.projection_matrix(K_r, T_r))
    for T in (T_l, T_r):
        wrong |= both & (((points - T[:3, 3]) @ T[:3, :3])[:, 2] <= 0.05)
    if hand is not None:
        wrong |= both & (np.linalg.norm(points - hand, axis=1) > MAX_FINGERTIP_TO_HAND_M)
    return wrong


class Perception:
    """All trackers of one robot; :meth:`process` runs one camera set."""

    def __init__(self, priors: list[ObjectPrior], config: PerceptionConfig | None = None,
                 motion: FingertipMotionModel | None = None, seed: int = 0):
        self.config = config or PerceptionConfig()
        self.priors = priors
        motion = motion or FingertipMotionModel.load()
        tracker_config = self.config.tracker
        if tracker_config.handedness != self.config.handedness:
            tracker_config = replace(tracker_config, handedness=self.config.handedness)
        self.trackers = {eye: FingertipTracker(tracker_config, motion, seed=seed + i) for i, eye in enumerate(EYES)}
        self.hand_filters = {eye: HandParticleFilter(seed=seed + 10 + i) for i, eye in enumerate(EYES)}
        self.hand_missing = {eye: 0 for eye in EYES}
        self.wide_skin: dict[str, np.ndarray | None] = {eye: None for eye in EYES}
        """Per wide view, the skin blobs of the last set's hand observation (None: no hand seen)."""
        self.unmatched = {eye: False for eye in EYES}
        """Per view: a fingertip it tracked found no partner in the other view on the last set."""
        self.sets = 0
        self.last_fingertips = np.zeros((5, 3))
        self.last_fingertips_ok = np.zeros(5, bool)
        self.last_hand = np.zeros(3)
        self.last_hand_stamp: int | None = None
        self.hand_moved: tuple[np.ndarray, np.ndarray] | None = None
        """The stereo hand's position (base frame) before and on this set, when tracked on both."""
        self.object_memory = ObjectMemory()
        self.vergence = VergenceCalibration()
        self.eye_filter = EyePoseFilter()
        self.head_tilt = HeadTilt()
        self.wrists = WristKinematics()
        self.gaze_offsets = self._initial_gaze_offsets()
        self.sets_without_hand = 0
        self.robot_hand_seen = False
        self.marker_positions: list[np.ndarray] = []
        """The wrist markers seen on the last set (base frame)."""
        self.held_gaze: np.ndarray | None = None
        """The workspace gaze's target, held while the robot's hand is near the object (:data:`GAZE_HOLD_M`)."""
        self.wrist_markers: dict[str, np.ndarray] = {}
        """Side → where the last set's joint readings put that wrist's marker ball (base frame)."""
        """A wrist marker was seen on the last set: the robot's arm may be in front of an object."""
        self.last_camera: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.ego: dict[str, CameraMotion] = {}

    def reset(self) -> None:
        self.last_camera = {}
        self.object_memory = ObjectMemory()
        self.vergence.reset()  # a new scene: the simulator draws new encoder offsets
        self.held_gaze = None
        self.marker_positions = []
        self.eye_filter.reset()
        self.gaze_offsets = self._initial_gaze_offsets()
        self.last_hand_stamp = None
        self.hand_moved = None
        self.unmatched = {eye: False for eye in EYES}
        self.last_fingertips_ok = np.zeros(5, bool)
        for tracker in self.trackers.values():
            tracker.reset()
        for f in self.hand_filters.values():
            f.initialised = False

    def process(self, frames: dict[str, CameraFrame], robot_grasping: bool = False,
                imu_orientation: np.ndarray | None = None, joints: dict[str, float] | None = None) -> PerceptionResult:
        """One camera set: ``frames`` maps ``{eye}_{kind}`` to its CameraFrame (missing views allowed);
        ``robot_grasping``: the robot is reproducing a grasp (the executor is busy), see
        :meth:`_workspace_target`; ``imu_orientation`` (w, x, y, z, world) of the head IMU and the
        eye ``joints``' readings at the set, when known, correct the cameras' tilt
        (:class:`~services.perception.head_tilt.HeadTilt`); the arm joints' readings among ``joints``
        tell the wrist markers apart (:class:`~services.perception.marker.WristKinematics`)."""
        good = self.eye_filter.smooth({name: f for name, f in frames.items() if usable(f)})
        if imu_orientation is not None and joints:
            good = self.head_tilt.correct(good, imu_orientation, joints)
        stamp = max((f.stamp_ns for f in frames.values()), default=0)
        wide = [good.get(f"{eye}_wide") for eye in EYES]
        silhouettes = None
        # once settled, a calibration that holds still while the robot grasps: its servo compares the
        # object and its hand in the same views, and a correction changing under it moves the object
        # it reaches for
        frozen = robot_grasping and self.vergence.settled
        if self.sets % max(self.config.objects_every, 1) == 0 and all(wide) and self.priors:
            silhouettes = tuple(segment_objects(f.image, self.priors) for f in wide)
            # the robot's own wrist marker is a ball of known size too: the only size cue next to a box;
            # not once it nears an object, which is then remembered from the views before
            # (ObjectMemory.hand_reach_m): a correction changing after them moves the marker alone
            balls = [whole_marker(f.image) for f in wide]
            if all(balls) and not frozen and not self._marker_near_object():
                self.vergence.observe(tuple({MARKER_PRIOR.object_id: b} for b in balls), wide[0], wide[1], [MARKER_PRIOR])
        good = self.vergence.correct(good)
        self._ego_motion(good)
        hand = self._hand(good, stamp)
        if silhouettes is not None:
            # nothing in front of the objects (no skin near them, the robot's hand not in view), and
            # not frozen (above). The finding corrects the sets after this one.
            if self.sets_without_hand > 0 and not self.robot_hand_seen and not frozen:
                self.vergence.observe(silhouettes, wide[0], wide[1], self.priors,
                                      skin=(self.wide_skin["left"], self.wide_skin["right"]))
        fingertips, views = self._fingertips(good, None if hand.lost else hand.position)
        self.wrist_markers = self.wrists.markers(joints) if joints else {}
        markers = self._markers(good, self.wrist_markers)
        objects = None
        if self.sets % max(self.config.objects_every, 1) == 0:
            # while the robot grasps, its arm passes between the cameras and the objects, its wrist
            # marker often out of view (measured: an object hidden for a second by the arm moving to
            # its pre-grasp pose, with no marker seen, was forgotten and the grasp aborted)
            in_view = not hand.lost or bool(markers) or robot_grasping
            # where the hands are: the robot's at its wrist markers, the demonstrator's at the palm; a
            # robot grasping with no marker seen has its arm somewhere in front, unknown where
            hands = [m.position for m in markers] + ([] if hand.lost else [hand.position])
            located = bool(markers) or not robot_grasping
            objects = self._objects(good, silhouettes, hand_in_view=in_view,
                                    hands=np.array(hands).reshape(-1, 3) if located else None)
        self.robot_hand_seen = any(not m.lost for m in markers)
        self.marker_positions = [m.position for m in markers if not m.lost]
        for message in (hand, fingertips, objects, *markers):
            if message is not None:
                message.stamp_ns = stamp
                message.frame = "base"
        target = self._gaze_target(hand, fingertips, markers, robot_grasping)
        self.sets += 1
        return PerceptionResult(hand, fingertips, objects, markers, target, views)

    def _marker_near_object(self) -> bool:
        """Whether a wrist marker of the last set lies within ``ObjectMemory.hand_reach_m`` of a known object."""
        reach = self.object_memory.hand_reach_m
        return any(np.linalg.norm(m - o.centre) < reach for m in self.marker_positions
                   for o in self.object_memory.known.values())

    def _initial_gaze_offsets(self) -> np.ndarray:
        return np.tile([0.0, 0.0, self.config.initial_gaze_lift_m], (5, 1))

    def _gaze_target(self, hand: HandTrack, fingertips: FingertipTrack, markers: list[MarkerTrack],
                     robot_grasping: bool) -> np.ndarray | None:
        """Where the foveal views should look: at the hand plus the fingertips' mean offset from it
        (at first, and again once hand and fingertips were lost,
        :attr:`PerceptionConfig.initial_gaze_lift_m` up). Each fingertip keeps its own offset: a
        triangulated one its current offset, a lost one its last offset moved as the seen ones'
        moved, so the target neither jumps when some fingertips drop out nor stays where they were
        while the hand turns (the reaching hand turns its fingers from up to down, 0.18 m in a
        tripod's reach; held at the offset of the last set with four fingertips, the target stayed
        above the hand and the fingertips left the foveal views). With the hand lost, at the
        triangulated fingertips (two or more) with the lost ones' offsets from them; the offsets
        go back to the initial lift only once the hand has been gone for
        :data:`GAZE_FORGET_AFTER_SETS` (a stereo palm lost for a few sets near the object had reset
        them, and the gaze went up while the fingers pointed down). Without a human hand for
        :data:`WORKSPACE_GAZE_AFTER_SETS` sets, while the robot grasps, at its own workspace."""
        seen = ~fingertips.lost
        tracked = seen.sum() >= 4 and fingertips.confidence[seen].mean() > 0.5
        self.sets_without_hand = self.sets_without_hand + 1 if hand.lost and not tracked else 0
        if hand.lost:
            if seen.sum() >= 2:
                return fingertips.position[seen].mean(axis=0) + self.gaze_offsets.mean(axis=0) - self.gaze_offsets[seen].mean(axis=0)
            if self.sets_without_hand >= GAZE_FORGET_AFTER_SETS:
                # the hand has left: the next one is first seen open, look at all of it
                self.gaze_offsets = self._initial_gaze_offsets()
            if self.sets_without_hand < WORKSPACE_GAZE_AFTER_SETS:
                return None
            return self._workspace_target(markers, robot_grasping)
        if seen.any():
            offsets = self.gaze_offsets.copy()
            now = fingertips.position[seen] - hand.position
            offsets[~seen] += (now - offsets[seen]).mean(axis=0)
            offsets[seen] = now
            if np.linalg.norm(offsets.mean(axis=0)) <= MAX_GAZE_OFFSET_M:  # farther, some fingertip is on something else
                self.gaze_offsets = offsets
        return hand.position + self.gaze_offsets.mean(axis=0)

    def _workspace_target(self, markers: list[MarkerTrack], robot_grasping: bool) -> np.ndarray | None:
        """While the robot grasps, its own hand and the object it reaches for (the position-based
        visual servo of §7.5 needs both in view): the known object nearest a seen wrist marker,
        moved towards it (:data:`MARKER_PULL_MAX_M`), or the marker when no object is known; with no
        marker seen, the same with the markers where the joint readings put them
        (:attr:`wrist_markers`), else the middle of the known objects, where its hand will come.
        Otherwise None (the head stays): the next demonstration starts where the robot looks.
        (Looking at the object alone, a grasp whose wrist comes from the right of it, the cylinder's
        wraps turned by 112–135°, kept the ball a few pixels beyond the right border of both wide
        views for the whole approach, which aborted as "perception lost the hand marker".)"""
        if not robot_grasping:
            self.held_gaze = None
            return None
        if self.held_gaze is not None:
            return self.held_gaze
        objects = np.array([o.centre for o in self.object_memory.known.values()]).reshape(-1, 3)
        seen = [m.position for m in markers if not m.lost] or list(self.wrist_markers.values())
        if not seen:
            return objects.mean(axis=0) if len(objects) else None
        if not len(objects):
            return seen[0]
        distances = np.linalg.norm(objects[None] - np.array(seen)[:, None], axis=2)  # marker × object
        m, o = np.unravel_index(distances.argmin(), distances.shape)
        towards_marker = 0.5 * (seen[m] - objects[o])
        target = objects[o] + towards_marker * min(1.0, MARKER_PULL_MAX_M / max(float(np.linalg.norm(towards_marker)), 1e-9))
        if distances[m, o] < GAZE_HOLD_M:
            self.held_gaze = target
        return target

    def fingertip_step(self, frames: dict[str, CameraFrame]) -> FingertipTrack:
        """Only the fingertip pipeline (both foveal views, triangulation) on a camera set."""
        good = {name: f for name, f in frames.items() if usable(f) and name.endswith("_foveal")}
        self._ego_motion(good)
        return self._fingertips(good)[0]

    def _ego_motion(self, frames: dict[str, CameraFrame]) -> None:
        """Per view, the camera's own motion since its previous frame."""
        self.ego = {}
        for name, f in frames.items():
            if name in self.last_camera:
                self.ego[name] = CameraMotion(*self.last_camera[name], f.K, f.T_base_cam)
            self.last_camera[name] = (f.K, f.T_base_cam)

    # -- hand (wide views) ---------------------------------------------------------------

    def _hand(self, frames: dict[str, CameraFrame], stamp: int) -> HandTrack:
        uv = np.zeros((2, 2))
        ellipses = np.zeros((2, 5))
        seen = []
        observed = {}
        for i, eye in enumerate(EYES):
            frame = frames.get(f"{eye}_wide")
            pf = self.hand_filters[eye]
            motion = self.ego.get(f"{eye}_wide")
            if motion is not None and pf.initialised:
                depth = float((self.last_hand - motion.T_prev[:3, 3]) @ motion.T_prev[:3, 2])
                pf.particles[:, :2] = motion.map(pf.particles[:, :2], depth if depth > HAND_DEPTH_RANGE_M[0] else None)
            near = pf.estimate()[:2] + pf.velocity if pf.initialised else None
            obs = observe_hand(frame.image, near=near) if frame is not None else None
            self.wide_skin[eye] = None if obs is None else obs.skin
            if obs is None:
                self.hand_missing[eye] += 1
                if self.hand_missing[eye] > 10:
                    pf.initialised = False
                if not pf.initialised:
                    continue
            else:
                self.hand_missing[eye] = 0
            state = pf.step(obs)
            uv[i] = state[:2]
            if obs is not None:
                ellipses[i] = [state[0], state[1], obs.ellipse[2], obs.ellipse[2] * state[3], state[2]]
                seen.append((eye, frame))
                observed[eye] = obs
        if len(seen) < 2:
            self.hand_moved = None
            return HandTrack(position=self.last_hand.copy(), uv=uv, ellipse=ellipses, confidence=0.0, lost=True)
        (_, fl), (_, fr) = seen
        P_l = stereo.projection_matrix(fl.K, fl.T_base_cam)
        P_r = stereo.projection_matrix(fr.K, fr.T_base_cam)
        position = stereo.triangulate(uv[0], uv[1], P_l, P_r)[0]
        position = self._silhouette_refined(position, uv[0], observed, fl, fr)
        F = stereo.fundamental_matrix(fl.K, fl.T_base_cam, fr.K, fr.T_base_cam)
        epi = float(stereo.epipolar_distance(uv[0], uv[1], F))
        confidence = float(np.exp(-epi / (2 * self.config.epipolar_tol_px)))
        depths = [float((position - f.T_base_cam[:3, 3]) @ f.T_base_cam[:3, 2]) for f in (fl, fr)]
        in_range = all(HAND_DEPTH_RANGE_M[0] < z < HAND_DEPTH_RANGE_M[1] for z in depths)
        lost = epi > 4 * self.config.epipolar_tol_px or not in_range
        if not lost and self.last_hand_stamp is not None:
            reach = HAND_MAX_SPEED_M_S * max(stamp - self.last_hand_stamp, 0) * 1e-9 + HAND_JUMP_MARGIN_M
            lost = bool(np.linalg.norm(position - self.last_hand) > reach)
        self.hand_moved = None
        if not lost:
            if self.last_hand_stamp is not None:
                self.hand_moved = (self.last_hand, position)
            self.last_hand = position
            self.last_hand_stamp = stamp
        return HandTrack(position=position, uv=uv, ellipse=ellipses, confidence=confidence, lost=bool(lost))

    def _silhouette_refined(self, position: np.ndarray, uv_left: np.ndarray, observed: dict, fl: CameraFrame,
                            fr: CameraFrame) -> np.ndarray:
        """The hand's 3-D position at the depth where the two wide views' skin silhouettes around
        the left palm agree (``stereo.silhouette_depth``), on the left view's ray through the
        palm; the triangulated ``position`` where they do not fix one. The depth is searched
        around both the triangulated and the last position's depth (a fast hand can put the
        two views' blob centres far out of agreement)."""
        left, right = observed["left"], observed["right"]
        half = int(np.clip(2 * left.palm_radius, 8, 40))
        matches = []
        for p in (position, self.last_hand):
            depth = float((p - fl.T_base_cam[:3, 3]) @ fl.T_base_cam[:3, 2])
            near, far = max(depth - HAND_SEARCH_M, HAND_DEPTH_RANGE_M[0]), min(depth + HAND_SEARCH_M, HAND_DEPTH_RANGE_M[1])
            if far > near:
                match = stereo.silhouette_depth(left.skin, right.skin, uv_left, fl.K, fl.T_base_cam, fr.K,
                                                fr.T_base_cam, (near, far), half)
                matches += [match] if match is not None else []
        if not matches:
            return position
        depth = min(matches, key=lambda m: m[1])[0]
        ray = np.linalg.inv(fl.K) @ np.array([uv_left[0], uv_left[1], 1.0])
        return fl.T_base_cam[:3, 3] + depth * (fl.T_base_cam[:3, :3] @ ray)

    # -- fingertips (foveal views) ---------------------------------------------------------

    def _fingertips(self, frames: dict[str, CameraFrame], hand: np.ndarray | None = None) -> tuple[FingertipTrack, dict[str, ViewEstimate]]:
        """Both foveal trackers and the triangulation; ``hand`` (base frame) gives each its depth."""
        views: dict[str, ViewEstimate] = {}
        for eye in EYES:
            frame = frames.get(f"{eye}_foveal")
            if frame is None:
                views[eye] = ViewEstimate.nothing()
                continue
            depth = self._fingertip_depths(frame, hand)
            views[eye] = self.trackers[eye].process(frame.image, self.ego.get(f"{eye}_foveal"), depth,
                                                    suspect=self.unmatched[eye], hand_step_px=self._hand_step(frame))
        uv = np.stack([views[e].uv for e in EYES])
        radius = np.stack([views[e].radius for e in EYES])
        lost = np.ones(5, bool)
        confidence = np.zeros(5)
        position = self.last_fingertips.copy()
        tracked = views
        fl, fr = frames.get("left_foveal"), frames.get("right_foveal")
        if fl is not None and fr is not None:
            unconfirmed = stereo_unconfirmed(views["left"], views["right"], (fl.K, fl.T_base_cam), (fr.K, fr.T_base_cam), hand)
            views = {eye: replace(view, lost=view.lost | unconfirmed, confidence=np.where(unconfirmed, 0.0, view.confidence))
                     for eye, view in views.items()}
            left, right = views["left"], views["right"]
            F = stereo.fundamental_matrix(fl.K, fl.T_base_cam, fr.K, fr.T_base_cam)
            P_l = stereo.projection_matrix(fl.K, fl.T_base_cam)
            P_r = stereo.projection_matrix(fr.K, fr.T_base_cam)
            cost = stereo.epipolar_distance(left.uv[:, None, :], right.uv[None, :, :], F)
            cost = cost + LABEL_MISMATCH_PX * (1 - np.eye(5))
            cost[left.lost] = 1e6
            cost[:, right.lost] = 1e6
            rows, cols = linear_sum_assignment(cost)
            for j, k in zip(rows, cols):
                epi = cost[j, k] - (LABEL_MISMATCH_PX if j != k else 0.0)
                if cost[j, k] >= 1e6 or epi > self.config.epipolar_tol_px:
                    continue
                point = stereo.triangulate(left.uv[j], right.uv[k], P_l, P_r)[0]
                in_front = all(((point - f.T_base_cam[:3, 3]) @ f.T_base_cam[:3, :3])[2] > 0.05 for f in (fl, fr))
                if not in_front or (hand is not None and np.linalg.norm(point - hand) > MAX_FINGERTIP_TO_HAND_M):
                    continue
                position[j] = point
                lost[j] = False
                agree = 1.0 if j == k else 0.5
                confidence[j] = agree * min(left.confidence[j], right.confidence[k]) * np.exp(-epi / self.config.epipolar_tol_px)
        self.last_fingertips = position.copy()
        self.last_fingertips_ok = ~lost
        both = fl is not None and fr is not None
        self.unmatched = {eye: both and bool((lost & ~tracked[eye].lost).any()) for eye in EYES}
        track = FingertipTrack(
            position=position, uv=uv, radius_px=radius, confidence=confidence, lost=lost,
            reinitialised=bool(views["left"].reinitialised or views["right"].reinitialised),
        )
        return track, views

    def _hand_step(self, frame: CameraFrame) -> np.ndarray | None:
        """The stereo hand's own motion (px) in ``frame``'s camera since it was last tracked (both
        positions projected with the camera's pose now, so the head's motion is not in it), or None."""
        if self.hand_moved is None:
            return None
        uv, depth = stereo.project(np.stack(self.hand_moved), frame.K, frame.T_base_cam)
        if not np.all(depth > HAND_DEPTH_RANGE_M[0]):
            return None
        return uv[1] - uv[0]

    # -- objects and markers (wide, and foveal for markers) ---------------------------------

    def _fingertip_depths(self, frame: CameraFrame, hand: np.ndarray | None) -> np.ndarray | None:
        """Depths (5,) m of the fingertips in a camera: each one's last triangulated position, a finger
        lost there at the tracked ones' mean depth, else all at the hand's; None without either."""
        origin, axis = frame.T_base_cam[:3, 3], frame.T_base_cam[:3, 2]
        if self.last_fingertips_ok.any():
            depths = (self.last_fingertips - origin) @ axis
            depths[~self.last_fingertips_ok] = depths[self.last_fingertips_ok].mean()
            return depths
        return None if hand is None else np.full(5, float((hand - origin) @ axis))

    def _objects(self, frames: dict[str, CameraFrame], silhouettes: tuple[dict[str, Silhouette], ...] | None,
                 hand_in_view: bool, hands: np.ndarray | None) -> ObjectTrack:
        """Objects in the wide views (``silhouettes``: theirs, when both were usable), and the
        remembered ones the views do not contradict (:class:`ObjectMemory`; ``hands``: where the
        hands in view are, None when not known)."""
        wide = [frames[f"{eye}_wide"] for eye in EYES if f"{eye}_wide" in frames]
        if not self.priors:
            return ObjectTrack()
        seen = silhouettes or tuple(segment_objects(f.image, self.priors) for f in wide)
        views = [(s, f.K, f.T_base_cam) for s, f in zip(seen, wide)]
        estimates = triangulate_objects(views[0], views[1], self.priors) if len(views) == 2 else []
        found = self.object_memory.update(estimates, self.priors, views, hand_in_view, hands)
        track = ObjectTrack(
            labels=[o.object_id for o in found], shapes=[o.shape for o in found],
            center=np.array([o.centre for o in found]).reshape(-1, 3),
            size=np.array([o.size for o in found]).reshape(-1, 3),
            confidence=np.array([o.confidence for o in found]),
        )
        return track

    def _markers(self, frames: dict[str, CameraFrame], expected: dict[str, np.ndarray] | None = None
                 ) -> list[MarkerTrack]:
        """The wrist markers of one set; ``expected`` (side → where the joint readings put that
        wrist's ball, :class:`~services.perception.marker.WristKinematics`) tells the wrists apart."""
        views = {name: (f.image, f.K, f.T_base_cam) for name, f in frames.items()}
        out = []
        for m in locate_markers(views, expected=expected or None):
            uv = np.zeros((2, 2))
            for i, eye in enumerate(EYES):
                for kind in ("wide", "foveal"):
                    if f"{eye}_{kind}" in m.uv:
                        uv[i] = m.uv[f"{eye}_{kind}"]
                        break
            out.append(MarkerTrack(side=m.side, position=m.position, uv=uv, confidence=m.confidence, lost=False))
        return out
