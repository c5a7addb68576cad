"""The ARMAR-IIIb MuJoCo model: file location, names by group, hand coupling, camera geometry.

The model (``models/armar3b.xml``) follows ``shared/reference/armar3b.md``. Base frame, as in
the reference: x = robot's right, y = forward, z = up, origin on the floor under the
platform centre. Every body has identity orientation at the zero pose.

Dynamics: position servos (``kp``, damping ratio 1, force limits) on the platform, hip, head,
eye and arm joints, with gravity compensation of the robot's own links (bodies have
``gravcomp=1``); pneumatic hand actuators are compliant position servos behind a first-order
pressure lag (``dyntype=filterexact``, 80 ms) with torque limits, see :data:`HAND_COUPLING`.

Composing a scene: load the robot as the root spec and add the scene to it, so the robot's
compiler settings (radians) and options apply::

    spec = load_spec()
    table = spec.worldbody.add_body(name="table", pos=[0, 0.75, 0.4])
    table.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.4, 0.3, 0.4])
    model = spec.compile()

Other specs (objects, the demonstrator) can be attached to the robot spec with
``spec.attach(child, frame=spec.worldbody.add_frame(pos=...), prefix="demo_")``; every robot
name is unique and the robot file has no default classes, so nothing clashes. Attaching the
robot into another root spec also works (MuJoCo 4 keeps its radians), but then the parent's
``<option>`` wins (MuJoCo warns): use timestep 0.002, ``implicitfast``, elliptic cones and
impratio 10 there as the robot file does. Collision bits: robot geoms have
``contype=2, conaffinity=1``; they collide with ordinary geoms (default ``contype=1``) and
never with each other. A scene geom that must not touch the robot needs bit 0 of its
``contype`` and bit 1 of its ``conaffinity`` clear, e.g. ``contype=4, conaffinity=4``.
Visual-only robot geoms (marker balls) have ``contype=conaffinity=0`` and group 1; sites
are in group 4 (hidden by default).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType

import mujoco
import numpy as np

MODEL_PATH = Path(__file__).with_name("models") / "armar3b.xml"

SIDES = ("right", "left")
_CODE = {"right": "R", "left": "L"}

DIGITS = ("thumb", "index", "middle", "ring", "pinkie")
"""Fingertip order used everywhere (thesis fingers 1..5)."""

PLATFORM_JOINTS = ("X_Platform", "Y_Platform", "Yaw_Platform")
HIP_JOINTS = ("Hip_Pitch", "Hip_Roll", "Hip_Yaw")
HEAD_JOINTS = ("Neck_1_Pitch", "Neck_2_Roll", "Neck_3_Yaw", "Head_Tilt")
EYE_JOINTS = ("Cameras", "Eye_Left", "Eye_Right")
_ARM_STEMS = ("Shoulder_1", "Shoulder_2", "Upperarm", "Elbow", "Underarm", "Wrist_1", "Wrist_2")


def _arm_joints(side: str) -> tuple[str, ...]:
    return tuple(f"{stem}_{_CODE[side]}" for stem in _ARM_STEMS)


def _hand_joints(side: str) -> tuple[str, ...]:
    c = _CODE[side]
    fingers = tuple(f"{digit.capitalize()}_{c}_J{k}" for digit in DIGITS for k in (0, 1))
    return (f"Hand_Palm_2_{c}",) + fingers


def _hand_coupling(side: str) -> dict[str, tuple[tuple[str, float], ...]]:
    c = _CODE[side]
    coupling = {f"{digit.capitalize()}_{c}_J{k}": ((f"{digit.capitalize()}_{c}_J{k}", 1.0),)
                for digit in ("thumb", "index", "middle") for k in (0, 1)}
    coupling[f"Ring_Pinkie_{c}"] = tuple((f"{d}_{c}_J{k}", 1.0) for d in ("Ring", "Pinkie") for k in (0, 1))
    coupling[f"Hand_Palm_2_{c}"] = ((f"Hand_Palm_2_{c}", 1.0),)
    return coupling


ARM_JOINTS = MappingProxyType({side: _arm_joints(side) for side in SIDES})
HAND_JOINTS = MappingProxyType({side: _hand_joints(side) for side in SIDES})
"""The 11 hand joints per side: palm, then thumb, index, middle, ring, pinkie (J0, J1)."""

HAND_COUPLING = MappingProxyType({side: MappingProxyType(_hand_coupling(side)) for side in SIDES})
"""Per side: hand actuator name -> ((joint, ratio), ...); joint angle = ratio * actuator target.

Ring J0/J1 and pinkie J0/J1 share one actuator (it drives ``Ring_*_J0``; joint equality
constraints make the other three follow one to one)."""

HAND_ACTUATORS = MappingProxyType({side: tuple(HAND_COUPLING[side]) for side in SIDES})
"""The 8 hand actuators per side: thumb J0, J1, index J0, J1, middle J0, J1, ring+pinkie, palm."""

JOINT_GROUPS = MappingProxyType({
    "platform": PLATFORM_JOINTS,
    "hip": HIP_JOINTS,
    "head": HEAD_JOINTS,
    "eyes": EYE_JOINTS,
    "right_arm": ARM_JOINTS["right"],
    "left_arm": ARM_JOINTS["left"],
    "right_hand": HAND_JOINTS["right"],
    "left_hand": HAND_JOINTS["left"],
})
"""All 49 joints by group. Platform, hip, head, eye and arm actuators carry their joint's name."""

ACTUATOR_GROUPS = MappingProxyType({
    **{group: joints for group, joints in JOINT_GROUPS.items() if not group.endswith("_hand")},
    "right_hand": HAND_ACTUATORS["right"],
    "left_hand": HAND_ACTUATORS["left"],
})
"""All 43 actuators by group: position servos named after their joint; pneumatic hand actuators."""

HAND_BODIES = MappingProxyType({side: f"hand_{_CODE[side]}" for side in SIDES})
"""Per side: the hand body (flange and palm 1); the fingers and palm 2 are its descendants."""

CAMERAS = ("left_wide", "left_foveal", "right_wide", "right_foveal")
CAMERA_RESOLUTION = (640, 480)
"""Image width, height in pixels of every eye camera."""

FT_SITES = MappingProxyType({side: f"{side}_ft" for side in SIDES})
FT_SENSORS = MappingProxyType({side: (f"{side}_ft_force", f"{side}_ft_torque") for side in SIDES})
"""Per side: (force, torque) sensor names; 3 values each, in the ``{side}_ft`` site frame
(the hand frame orientation, at the wrist centre, 40 mm before the flange). They give the
wrench the forearm exerts on everything beyond the sensor: at rest, the hand's weight
pointing up (+m·g) and its moment about the sensor origin."""

TOUCH_SENSORS = MappingProxyType(
    {side: tuple(f"{side}_{digit}_touch" for digit in DIGITS) + (f"{side}_palm_touch",) for side in SIDES})
"""Per side: thumb, index, middle, ring, pinkie, palm touch sensors (normal force, N)."""

TOUCH_SITES = MappingProxyType(
    {side: tuple(f"{side}_{digit}_pad" for digit in DIGITS) + (f"{side}_palm_pad",) for side in SIDES})
FINGERTIP_SITES = MappingProxyType({side: tuple(f"{side}_{digit}_tip" for digit in DIGITS) for side in SIDES})
"""Per side: contact points on the palm side of the five rounded fingertips."""

HAND_FRAME_SITES = MappingProxyType({side: f"{side}_hand_frame" for side in SIDES})
"""Hand base frame (flange): z along the fingers, -x the palm normal, y across (reference §2.1)."""

TCP_SITES = MappingProxyType({side: f"{side}_tcp" for side in SIDES})
MARKER_SITES = MappingProxyType({side: f"{side}_marker" for side in SIDES})
MARKER_GEOMS = MappingProxyType({side: f"{side}_marker_ball" for side in SIDES})
MARKER_RADIUS = 0.025
"""Radius (m) of the red wrist marker balls (rgba 1 0 0 1)."""

BASE_BODY = "platform"
"""The robot base frame of the reference: on the floor under the platform centre, moved by the
platform's X/Y slides and yaw; it equals the world frame when those three joints are zero."""

IMU_SITE = "head_imu"
IMU_SENSORS = ("head_imu_quat", "head_imu_gyro", "head_imu_accel")


def hand_joint_angles(side: str, actuator_targets: Mapping[str, float]) -> dict[str, float]:
    """Joint angles (rad) the hand's coupling gives for actuator targets (rad), unloaded hand."""
    coupling = HAND_COUPLING[side]
    unknown = set(actuator_targets) - set(coupling)
    if unknown:
        raise KeyError(f"not {side} hand actuators: {sorted(unknown)}")
    return {joint: ratio * float(target) for name, target in actuator_targets.items()
            for joint, ratio in coupling[name]}


def hand_actuator_targets(side: str, joint_angles: Mapping[str, float]) -> dict[str, float]:
    """Actuator targets (rad) closest, in least squares, to the given hand joint angles (rad).

    Joints not given leave their actuator out; a coupled actuator gets the least-squares value
    over the coupled joints that are given (e.g. the mean of ring and pinkie angles).
    """
    known = {joint for pairs in HAND_COUPLING[side].values() for joint, _ in pairs}
    unknown = set(joint_angles) - known
    if unknown:
        raise KeyError(f"not {side} hand joints: {sorted(unknown)}")
    targets = {}
    for name, pairs in HAND_COUPLING[side].items():
        given = [(ratio, float(joint_angles[joint])) for joint, ratio in pairs if joint in joint_angles]
        if given:
            targets[name] = sum(r * a for r, a in given) / sum(r * r for r, _ in given)
    return targets


def load_model() -> mujoco.MjModel:
    """Compile the robot model (robot and floor only)."""
    return mujoco.MjModel.from_xml_path(str(MODEL_PATH))


def load_spec() -> mujoco.MjSpec:
    """The robot as an editable spec, the root to compose a scene on."""
    return mujoco.MjSpec.from_file(str(MODEL_PATH))


def camera_intrinsics(model: mujoco.MjModel, name: str, width: int | None = None,
                      height: int | None = None) -> np.ndarray:
    """Pinhole matrix K (3×3, pixels) of a MuJoCo camera, OpenCV pixel convention.

    fy = (h/2) / tan(fovy/2), fx = fy (square pixels). OpenCV puts pixel centres at integer
    coordinates, so the principal point is ((w-1)/2, (h-1)/2). Width and height default to
    the camera's ``resolution``.
    """
    cam_id = model.camera(name).id
    w = int(model.cam_resolution[cam_id, 0]) if width is None else width
    h = int(model.cam_resolution[cam_id, 1]) if height is None else height
    f = 0.5 * h / np.tan(np.deg2rad(model.cam_fovy[cam_id]) / 2)
    return np.array([[f, 0.0, (w - 1) / 2], [0.0, f, (h - 1) / 2], [0.0, 0.0, 1.0]])


_MJ_TO_CV = np.diag([1.0, -1.0, -1.0])


def base_pose(data: mujoco.MjData) -> np.ndarray:
    """T_world_base (4×4) of the robot base frame (:data:`BASE_BODY`).

    ``np.linalg.inv(base_pose(d)) @ camera_pose_opencv(d, name)`` is T_base_cam.
    """
    body = data.body(BASE_BODY)
    pose = np.eye(4)
    pose[:3, :3] = body.xmat.reshape(3, 3)
    pose[:3, 3] = body.xpos
    return pose


def camera_pose_opencv(data: mujoco.MjData, name: str) -> np.ndarray:
    """T_world_cam (4×4) of a camera in the OpenCV convention (x right, y down, z = view).

    MuJoCo cameras look along their -z axis with +y up; this flips y and z. A world point p
    projects to K @ (R.T @ (p - t)) with R, t the rotation and translation of the result.
    """
    cam = data.camera(name)
    pose = np.eye(4)
    pose[:3, :3] = cam.xmat.reshape(3, 3) @ _MJ_TO_CV
    pose[:3, 3] = cam.xpos
    return pose
