"""Where the robot's parts are in the compiled scene model: joints, actuators, sensors, cameras, hands.

Names follow ``models/armar3b.xml`` (robot-model): joints and their position actuators share the
joint names of reference §1 (``Shoulder_1_R``, ``Eye_Left``, …); the eight actuators of each hand
are ``Thumb_R_J0``, ``Thumb_R_J1``, ``Index_R_J0``, ``Index_R_J1``, ``Middle_R_J0``,
``Middle_R_J1``, ``Ring_Pinkie_R`` (ring and pinkie coupled) and ``Hand_Palm_2_R``; sites and
sensors are ``{side}_ft``, ``{side}_{digit}_touch``, ``{side}_{digit}_tip``, ``{side}_marker``,
``{side}_hand_frame`` and ``head_imu``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

CAMERA_NAMES = ("left_wide", "left_foveal", "right_wide", "right_foveal")
SIDES = ("left", "right")
DIGITS = ("thumb", "index", "middle", "ring", "pinkie")
TOUCH_PADS = (*DIGITS, "palm")
BASE_BODY = "platform"
HAND_BODY = {"right": "hand_R", "left": "hand_L"}
MODEL_FILE = Path(__file__).resolve().parent / "models" / "armar3b.xml"

HOME_POSTURE = {
    "Neck_1_Pitch": 0.64,
    "Neck_3_Yaw": 0.15,
    "Cameras": -0.34,
    "Shoulder_2_R": 0.15,
    "Shoulder_2_L": 0.15,
    "Elbow_R": -1.2,
    "Elbow_L": -1.2,
}
"""The initial posture: the head nods forward and the eyes tilt down so the wide views see the
table; the arms hang lowered beside the table, out of the view and of the demonstrator's way."""


def load_robot_spec() -> mujoco.MjSpec:
    """The ARMAR-IIIb robot file as an editable spec (the scene is added to it)."""
    return mujoco.MjSpec.from_file(str(MODEL_FILE))


def opencv_pose(data: mujoco.MjData, camera_id: int) -> np.ndarray:
    """Camera → world pose with OpenCV axes (x right, y down, z along the view) from MuJoCo's (−z view, y up)."""
    pose = np.eye(4)
    pose[:3, :3] = data.cam_xmat[camera_id].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
    pose[:3, 3] = data.cam_xpos[camera_id]
    return pose


@dataclass(frozen=True)
class HandLayout:
    body: int
    frame_site: int
    fingertip_sites: np.ndarray
    marker_site: int
    bodies: frozenset[int]


@dataclass(frozen=True)
class ImuLayout:
    site: int
    site_name: str
    gyro: int
    accelerometer: int


class RobotLayout:
    """Indices of the robot's joints, actuators, sensors and hands in a compiled scene model."""

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        robot_joints = [
            j for j in range(model.njnt)
            if model.jnt_type[j] in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
            and not model.joint(j).name.startswith(("object_", "demo_"))
        ]
        self.joint_ids = np.array(robot_joints, int)
        self.joint_names = [model.joint(j).name for j in robot_joints]
        self.joint_qpos = model.jnt_qposadr[self.joint_ids]
        self.joint_dof = model.jnt_dofadr[self.joint_ids]
        self.actuator_ids = np.arange(model.nu)
        self.command_names = [model.actuator(a).name for a in range(model.nu)]
        self.actuator_joint = model.actuator_trnid[:, 0].copy()
        self.command_aliases = {
            model.joint(int(j)).name: a
            for a, j in enumerate(self.actuator_joint)
            if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and model.joint(int(j)).name not in self.command_names
        }
        lower = np.full(model.nu, -np.inf)
        upper = np.full(model.nu, np.inf)
        for a in range(model.nu):
            if model.actuator_ctrllimited[a]:
                lower[a], upper[a] = model.actuator_ctrlrange[a]
            elif model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
                j = int(self.actuator_joint[a])
                if model.jnt_limited[j]:
                    lower[a], upper[a] = model.jnt_range[j]
        self.command_lower, self.command_upper = lower, upper
        self.hand_actuator_ids = np.array(
            [a for a, n in enumerate(self.command_names) if n not in self.joint_names], int
        )
        self.hand_actuator_names = [self.command_names[a] for a in self.hand_actuator_ids]
        self.base_body = model.body(BASE_BODY).id
        self.ft = {
            side: (
                model.sensor_adr[model.sensor(f"{side}_ft_force").id],
                model.sensor_adr[model.sensor(f"{side}_ft_torque").id],
                f"{side}_ft",
            )
            for side in SIDES
        }
        self.touch = {
            side: (
                [f"{side}_{pad}" for pad in TOUCH_PADS],
                np.array([model.sensor_adr[model.sensor(f"{side}_{pad}_touch").id] for pad in TOUCH_PADS]),
            )
            for side in SIDES
        }
        self.imu = ImuLayout(
            site=model.site("head_imu").id,
            site_name="head_imu",
            gyro=model.sensor_adr[model.sensor("head_imu_gyro").id],
            accelerometer=model.sensor_adr[model.sensor("head_imu_accel").id],
        )
        self.hands = {}
        for side in SIDES:
            body = model.body(HAND_BODY[side]).id
            subtree = frozenset(b for b in range(model.nbody) if self._descends(b, body))
            self.hands[side] = HandLayout(
                body=body,
                frame_site=model.site(f"{side}_hand_frame").id,
                fingertip_sites=np.array([model.site(f"{side}_{d}_tip").id for d in DIGITS]),
                marker_site=model.site(f"{side}_marker").id,
                bodies=subtree,
            )

    def _descends(self, body: int, ancestor: int) -> bool:
        while body > 0:
            if body == ancestor:
                return True
            body = self.model.body_parentid[body]
        return False

    def apply_home(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Put the robot in :data:`HOME_POSTURE` (joint positions; the actuators hold it)."""
        for name, value in HOME_POSTURE.items():
            data.qpos[model.jnt_qposadr[model.joint(name).id]] = value

    def command_positions(self, data: mujoco.MjData) -> np.ndarray:
        """The current position of every commandable joint (the initial targets)."""
        return data.qpos[self.model.jnt_qposadr[self.actuator_joint]].copy()

    @staticmethod
    def intrinsics(model: mujoco.MjModel, camera: str, width: int, height: int) -> np.ndarray:
        """Pinhole K of a MuJoCo camera (square pixels, from ``fovy``) with OpenCV's pixel-centre convention."""
        fovy = np.deg2rad(model.cam_fovy[model.camera(camera).id])
        f = 0.5 * height / np.tan(0.5 * fovy)
        return np.array([[f, 0.0, 0.5 * width - 0.5], [0.0, f, 0.5 * height - 0.5], [0.0, 0.0, 1.0]])
