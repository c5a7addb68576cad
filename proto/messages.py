"""Every message type of the wire contract (DESIGN §4), one dataclass each.

Geometry is in metres and radians, in the frame named by ``frame`` (the robot base
frame ``base`` unless stated). Quaternions are (w, x, y, z). Camera frames follow the
OpenCV convention (x right, y down, z along the optical axis).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated

import numpy as np

from proto.errors import DecodeError
from proto.message import Message
from proto.schema import Array

F64 = "float64"

Vec3 = Annotated[np.ndarray, Array(F64, (3,))]
Quat = Annotated[np.ndarray, Array(F64, (4,))]
Pose = Annotated[np.ndarray, Array(F64, (4, 4))]
VecN = Annotated[np.ndarray, Array(F64, (None,))]
Points = Annotated[np.ndarray, Array(F64, (None, 3))]
Poses = Annotated[np.ndarray, Array(F64, (None, 4, 4))]
Fingers3 = Annotated[np.ndarray, Array(F64, (5, 3))]
Fingers = Annotated[np.ndarray, Array(F64, (5,))]
FingerFlags = Annotated[np.ndarray, Array("bool", (5,))]
Views2 = Annotated[np.ndarray, Array(F64, (2, 2))]

EYES = ("left", "right")
CAMERA_KINDS = ("wide", "foveal")
SIDES = ("left", "right")
CLOCK_MODES = ("realtime", "fast", "lockstep")


def _zeros(*shape: int) -> np.ndarray:
    return np.zeros(shape)


def _identity_quat() -> np.ndarray:
    return np.array([1.0, 0.0, 0.0, 0.0])


def _one_of(name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise DecodeError(f"field {name!r}: {value!r} is not one of {list(allowed)}")


def _same_length(message: str, names: list[str], *arrays: np.ndarray) -> None:
    for array in arrays:
        if len(array) != len(names):
            raise DecodeError(f"{message}: {len(names)} names but an array of length {len(array)}")
    if len(set(names)) != len(names):
        raise DecodeError(f"{message}: duplicate names")


# --- robot_sim → all -----------------------------------------------------------------


@dataclass(kw_only=True, eq=False)
class Clock(Message):
    """Simulation time (``stamp_ns``), the run mode and the measured real-time factor."""

    TYPE = "Clock"
    mode: str = "realtime"
    rtf: float = 0.0

    def check(self) -> None:
        _one_of("mode", self.mode, CLOCK_MODES)


@dataclass(kw_only=True, eq=False)
class CameraFrame(Message):
    """One RGB image with its intrinsics ``K`` and the camera pose at exposure.

    ``T_base_cam`` maps camera coordinates to the robot base frame, as the robot
    computes it from head kinematics (so it carries the robot's own calibration error).
    ``set_seq`` numbers the camera set (all four cameras of one exposure share it).
    """

    TYPE = "CameraFrame"
    eye: str = "left"
    kind: str = "wide"
    set_seq: int = 0
    image: Annotated[np.ndarray, Array("uint8", (None, None, 3))] = field(
        default_factory=lambda: np.zeros((0, 0, 3), np.uint8)
    )
    K: Annotated[np.ndarray, Array(F64, (3, 3))] = field(default_factory=lambda: np.eye(3))
    T_base_cam: Pose = field(default_factory=lambda: np.eye(4))

    def check(self) -> None:
        _one_of("eye", self.eye, EYES)
        _one_of("kind", self.kind, CAMERA_KINDS)
        if self.image.shape[0] > 4096 or self.image.shape[1] > 4096:
            raise DecodeError(f"image of {self.image.shape[:2]} pixels is larger than 4096×4096")


@dataclass(kw_only=True, eq=False)
class JointState(Message):
    """Encoder readings by joint name: position (rad or m), velocity, effort (N·m or N)."""

    TYPE = "JointState"
    names: list[str] = field(default_factory=list)
    position: VecN = field(default_factory=lambda: _zeros(0))
    velocity: VecN = field(default_factory=lambda: _zeros(0))
    effort: VecN = field(default_factory=lambda: _zeros(0))

    def check(self) -> None:
        _same_length("JointState", self.names, self.position, self.velocity, self.effort)


@dataclass(kw_only=True, eq=False)
class JointCommand(Message):
    """Target positions (and optional velocities; empty = none) for the named joints.

    ``source`` names the commanding service so robot_sim can report a joint claimed by
    two publishers (DESIGN §4, who commands what).
    """

    TYPE = "JointCommand"
    source: str = ""
    names: list[str] = field(default_factory=list)
    position: VecN = field(default_factory=lambda: _zeros(0))
    velocity: VecN = field(default_factory=lambda: _zeros(0))

    def check(self) -> None:
        _same_length("JointCommand", self.names, self.position)
        if len(self.velocity) not in (0, len(self.names)):
            raise DecodeError("JointCommand: velocity must be empty or one per joint")


@dataclass(kw_only=True, eq=False)
class Wrench(Message):
    """Wrist force-torque reading in the sensor frame (N, N·m)."""

    TYPE = "Wrench"
    side: str = "right"
    force: Vec3 = field(default_factory=lambda: _zeros(3))
    torque: Vec3 = field(default_factory=lambda: _zeros(3))

    def check(self) -> None:
        _one_of("side", self.side, SIDES)


@dataclass(kw_only=True, eq=False)
class Tactile(Message):
    """Normal contact force per touch sensor (N): the five fingertips and the palm."""

    TYPE = "Tactile"
    side: str = "right"
    sensors: list[str] = field(default_factory=list)
    force: VecN = field(default_factory=lambda: _zeros(0))

    def check(self) -> None:
        _one_of("side", self.side, SIDES)
        _same_length("Tactile", self.sensors, self.force)


@dataclass(kw_only=True, eq=False)
class Imu(Message):
    """Head IMU: orientation (w, x, y, z), angular velocity (rad/s), acceleration (m/s²)."""

    TYPE = "Imu"
    orientation: Quat = field(default_factory=_identity_quat)
    angular_velocity: Vec3 = field(default_factory=lambda: _zeros(3))
    linear_acceleration: Vec3 = field(default_factory=lambda: _zeros(3))


# --- perception → learner, executor ------------------------------------------------------


@dataclass(kw_only=True, eq=False)
class HandTrack(Message):
    """The demonstrator's hand from the wide views: 3-D position and per-view blobs.

    ``uv`` holds the blob centre per view (row 0 left, row 1 right, pixels) and
    ``ellipse`` the fitted ellipse per view (cx, cy, semi-major, semi-minor, angle rad).
    """

    TYPE = "HandTrack"
    position: Vec3 = field(default_factory=lambda: _zeros(3))
    uv: Views2 = field(default_factory=lambda: _zeros(2, 2))
    ellipse: Annotated[np.ndarray, Array(F64, (2, 5))] = field(default_factory=lambda: _zeros(2, 5))
    confidence: float = 0.0
    lost: bool = True


@dataclass(kw_only=True, eq=False)
class FingertipTrack(Message):
    """Five fingertips (thumb … pinkie) triangulated from the two foveal views.

    ``uv`` is (view, finger, xy) in pixels of the left and right foveal images,
    ``radius_px`` (view, finger) the tracked fingertip circle radius.
    """

    TYPE = "FingertipTrack"
    position: Fingers3 = field(default_factory=lambda: _zeros(5, 3))
    uv: Annotated[np.ndarray, Array(F64, (2, 5, 2))] = field(default_factory=lambda: _zeros(2, 5, 2))
    radius_px: Annotated[np.ndarray, Array(F64, (2, 5))] = field(default_factory=lambda: _zeros(2, 5))
    confidence: Fingers = field(default_factory=lambda: _zeros(5))
    lost: FingerFlags = field(default_factory=lambda: np.ones(5, bool))
    reinitialised: bool = False


@dataclass(kw_only=True, eq=False)
class ObjectTrack(Message):
    """Objects seen in the wide views, matched to the object catalog by colour.

    Per object: ``labels`` (catalog id), ``shapes``, ``center`` (m), ``size`` (the
    estimated extent along the base axes, m) and ``confidence``.
    """

    TYPE = "ObjectTrack"
    labels: list[str] = field(default_factory=list)
    shapes: list[str] = field(default_factory=list)
    center: Points = field(default_factory=lambda: _zeros(0, 3))
    size: Points = field(default_factory=lambda: _zeros(0, 3))
    confidence: VecN = field(default_factory=lambda: _zeros(0))

    def check(self) -> None:
        _same_length("ObjectTrack", self.labels, self.center, self.size, self.confidence)
        if len(self.shapes) != len(self.labels):
            raise DecodeError("ObjectTrack: one shape per label")


@dataclass(kw_only=True, eq=False)
class MarkerTrack(Message):
    """The red wrist marker ball of one robot hand, triangulated from the wide views."""

    TYPE = "MarkerTrack"
    side: str = "right"
    position: Vec3 = field(default_factory=lambda: _zeros(3))
    uv: Views2 = field(default_factory=lambda: _zeros(2, 2))
    confidence: float = 0.0
    lost: bool = True

    def check(self) -> None:
        _one_of("side", self.side, SIDES)


@dataclass(kw_only=True, eq=False)
class StepAck(Message):
    """A lockstep participant is done with the camera set stamped ``stamp_ns``."""

    TYPE = "StepAck"
    service: str = ""


# --- learner, library, executor events --------------------------------------------------

LEARNER_EVENT_KINDS = (
    "demonstration_started",
    "demonstration_ended",
    "segmented",
    "classified",
    "primitive_created",
    "primitive_updated",
    "failed",
)


@dataclass(kw_only=True, eq=False)
class LearnerEvent(Message):
    """One step of online learning; ``reason`` says why on ``failed``."""

    TYPE = "LearnerEvent"
    kind: str = "demonstration_started"
    demonstration_id: str = ""
    primitive: str = ""
    version: int = 0
    reason: str = ""
    detail: dict = field(default_factory=dict)

    def check(self) -> None:
        _one_of("kind", self.kind, LEARNER_EVENT_KINDS)


@dataclass(kw_only=True, eq=False)
class DemonstrationLabel(Message):
    """What the demonstrator says about the next demonstration (thesis A.4: human feedback).

    Sent to the learner's label queryable before (or during) a demonstration; the learner
    answers with the label it stored. ``grasp_type`` is a canonical id; ``fingers`` the
    fingers involved (0 thumb … 4 pinkie, empty: from the grasp type); ``volar`` palm
    contact (``palm`` = "yes", "no" or "" for: from the grasp type).
    """

    TYPE = "DemonstrationLabel"
    grasp_type: str = ""
    fingers: list[int] = field(default_factory=list)
    palm: str = ""
    object_id: str = ""

    def check(self) -> None:
        if not self.grasp_type:
            raise DecodeError("DemonstrationLabel: grasp_type is required")
        if len(self.fingers) > 5 or len(set(self.fingers)) != len(self.fingers) or any(
                not isinstance(f, int) or not 0 <= f <= 4 for f in self.fingers):
            raise DecodeError("DemonstrationLabel: fingers must be distinct indices 0..4")
        _one_of("palm", self.palm, ("", "yes", "no"))


@dataclass(kw_only=True, eq=False)
class LibraryEvent(Message):
    """A committed library change; ``audit_id`` lets a subscriber catch up via /v1/events."""

    TYPE = "LibraryEvent"
    action: str = "created"
    target: str = "primitive"
    primitive: str = ""
    version: int = 0
    alias: str = ""
    audit_id: int = 0
    etag: str = ""

    def check(self) -> None:
        _one_of("action", self.action, ("created", "updated", "deleted"))
        _one_of("target", self.target, ("primitive", "version", "alias", "demonstration"))


@dataclass(kw_only=True, eq=False)
class GraspRequest(Message):
    """Grasp a perceived object with a grasp type or a primitive ``NAME[@ALIAS|@VERSION]``."""

    TYPE = "GraspRequest"
    request_id: str = ""
    object_id: str = ""
    grasp_type: str = ""
    primitive: str = ""
    servo: bool = True
    coupling: bool = True

    def check(self) -> None:
        if not self.request_id:
            raise DecodeError("GraspRequest: request_id is required")
        if not self.object_id:
            raise DecodeError("GraspRequest: object_id is required")
        if bool(self.grasp_type) == bool(self.primitive):
            raise DecodeError("GraspRequest: give exactly one of grasp_type and primitive")


@dataclass(kw_only=True, eq=False)
class GraspCancel(Message):
    """Cancel the running grasp request ``request_id``."""

    TYPE = "GraspCancel"
    request_id: str = ""


@dataclass(kw_only=True, eq=False)
class GraspResult(Message):
    """The outcome of a grasp request."""

    TYPE = "GraspResult"
    request_id: str = ""
    success: bool = False
    phase: str = ""
    reason: str = ""
    final_hand_error_m: float = 0.0
    duration_s: float = 0.0
    detail: dict = field(default_factory=dict)


@dataclass(kw_only=True, eq=False)
class ExecutorStatus(Message):
    """Progress of the running grasp: phase, phase progress 0..1, servoing error (m)."""

    TYPE = "ExecutorStatus"
    request_id: str = ""
    busy: bool = False
    phase: str = "idle"
    progress: float = 0.0
    hand_error_m: float = 0.0
    coupling_force: float = 0.0


@dataclass(kw_only=True, eq=False)
class ServiceStatus(Message):
    """Health counters of one service, published periodically on its status key."""

    TYPE = "ServiceStatus"
    service: str = ""
    messages_in: int = 0
    messages_out: int = 0
    dropped: int = 0
    uptime_s: float = 0.0
    ready: bool = True
    """False while the service still warms up (compiles) what its work needs."""
    detail: dict = field(default_factory=dict)


# --- robot_sim queries ---------------------------------------------------------------------


@dataclass(kw_only=True, eq=False)
class SimReset(Message):
    """Restore the initial scene and robot state exactly."""

    TYPE = "SimReset"
    seed: int = 0


@dataclass(kw_only=True, eq=False)
class SimSpawn(Message):
    """Place catalog objects (ids) at poses in the world frame; ``replace`` clears others."""

    TYPE = "SimSpawn"
    object_ids: list[str] = field(default_factory=list)
    poses: Poses = field(default_factory=lambda: np.zeros((0, 4, 4)))
    replace: bool = True

    def check(self) -> None:
        _same_length("SimSpawn", self.object_ids, self.poses)


@dataclass(kw_only=True, eq=False)
class SimDemonstrate(Message):
    """Start a demonstration by the simulated human."""

    TYPE = "SimDemonstrate"
    grasp_type: str = ""
    object_id: str = ""
    speed: float = 1.0
    hand_scale: float = 1.0
    seed: int = 0

    def check(self) -> None:
        if not 0.25 <= self.speed <= 4.0:
            raise DecodeError("SimDemonstrate: speed must lie in [0.25, 4]")
        if not 0.85 <= self.hand_scale <= 1.15:
            raise DecodeError("SimDemonstrate: hand_scale must lie in [0.85, 1.15]")


@dataclass(kw_only=True, eq=False)
class SimInjectErrors(Message):
    """Error injection: encoder offsets, camera extrinsic error and sensor noise levels."""

    TYPE = "SimInjectErrors"
    encoder_offset_std_rad: float = 0.0
    camera_translation_m: float = 0.0
    camera_rotation_rad: float = 0.0
    image_noise_std: float = 0.0
    joint_noise_std_rad: float = 0.0
    ft_noise_std: float = 0.0
    seed: int = 0

    def check(self) -> None:
        values = (
            self.encoder_offset_std_rad,
            self.camera_translation_m,
            self.camera_rotation_rad,
            self.image_noise_std,
            self.joint_noise_std_rad,
            self.ft_noise_std,
        )
        if min(values) < 0:
            raise DecodeError("SimInjectErrors: error levels must not be negative")


@dataclass(kw_only=True, eq=False)
class SimReply(Message):
    """Reply to any sim query: ``ok``, or ``error`` with the reason; ``detail`` carries data."""

    TYPE = "SimReply"
    ok: bool = True
    error: str = ""
    detail: dict = field(default_factory=dict)


# --- ground truth (robot_sim → benchmarks and tests only) ---------------------------------


@dataclass(kw_only=True, eq=False)
class GtDemonstrator(Message):
    """The demonstrator's true fingertips (world) and hand pose, and its motion phase."""

    TYPE = "GtDemonstrator"
    active: bool = False
    phase: str = ""
    grasp_type: str = ""
    object_id: str = ""
    hand_pose: Pose = field(default_factory=lambda: np.eye(4))
    fingertips: Fingers3 = field(default_factory=lambda: _zeros(5, 3))


@dataclass(kw_only=True, eq=False)
class GtObjects(Message):
    """True object poses in the world frame."""

    TYPE = "GtObjects"
    object_ids: list[str] = field(default_factory=list)
    poses: Poses = field(default_factory=lambda: np.zeros((0, 4, 4)))

    def check(self) -> None:
        _same_length("GtObjects", self.object_ids, self.poses)


@dataclass(kw_only=True, eq=False)
class GtRobotHand(Message):
    """True pose, fingertips and marker centre of one robot hand (world frame)."""

    TYPE = "GtRobotHand"
    side: str = "right"
    pose: Pose = field(default_factory=lambda: np.eye(4))
    fingertips: Fingers3 = field(default_factory=lambda: _zeros(5, 3))
    marker: Vec3 = field(default_factory=lambda: _zeros(3))
    contacts: list[str] = field(default_factory=list)

    def check(self) -> None:
        _one_of("side", self.side, SIDES)


@dataclass(kw_only=True, eq=False)
class GtImagePoints(Message):
    """True pixel positions in one camera of the demonstrator's fingertips, hand and marker."""

    TYPE = "GtImagePoints"
    eye: str = "left"
    kind: str = "wide"
    set_seq: int = 0
    fingertips_uv: Annotated[np.ndarray, Array(F64, (5, 2))] = field(default_factory=lambda: _zeros(5, 2))
    fingertips_visible: FingerFlags = field(default_factory=lambda: np.zeros(5, bool))
    hand_uv: Annotated[np.ndarray, Array(F64, (2,))] = field(default_factory=lambda: _zeros(2))
    marker_uv: Annotated[np.ndarray, Array(F64, (2,))] = field(default_factory=lambda: _zeros(2))

    def check(self) -> None:
        _one_of("eye", self.eye, EYES)
        _one_of("kind", self.kind, CAMERA_KINDS)
