"""Where the robot's parts are in the compiled scene model: joints, actuators, sensors, cameras, hands.

Names come from :mod:`services.robot_sim.model` (robot-model): joints and their position
actuators share the joint names of reference §1 (``Shoulder_1_R``, ``Eye_Left``, …); each hand has
eight actuators (``HAND_ACTUATORS``: ``Thumb_R_J0``, ``Thumb_R_J1``, ``Index_R_J0``,
``Index_R_J1``, ``Middle_R_J0``, ``Middle_R_J1``, ``Ring_Pinkie_R``, ``Hand_Palm_2_R``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from services.robot_sim import model as robot

CAMERA_NAMES = robot.CAMERAS
SIDES = ("left", "right")

HOME_POSTURE = {
    "Shoulder_2_R": 0.15,
    "Shoulder_2_L": 0.15,
    "Elbow_R": -1.2,
    "Elbow_L": -1.2,
}
"""The initial arm posture: lowered beside the table, out of the view and of the demonstrator's
way. The head and eyes start looking at the default object place (:func:`gaze.look_at`)."""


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
    orientation: int
    gyro: int
    accelerometer: int


class RobotLayout:
    """Indices of the robot's joints, actuators, sensors and hands in a compiled scene model."""

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        robot_joints = [
            j for j in range(model.njnt)
            if int(model.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
            and not model.joint(j).name.startswith(("object_", "demo_"))
        ]
        self.joint_ids = np.array(robot_joints, int)
        self.joint_names = [model.joint(j).name for j in robot_joints]
        self.joint_qpos = model.jnt_qposadr[self.joint_ids]
        self.joint_dof = model.jnt_dofadr[self.joint_ids]
        self.actuator_ids = np.arange(model.nu)
        self.command_names = [model.actuator(a).name for a in range(model.nu)]
        self.actuator_joint = model.actuator_trnid[:, 0].copy()
        joint_actuators = [
            (a, model.joint(int(j)).name)
            for a, j in enumerate(self.actuator_joint)
            if int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)
        ]
        self.command_aliases = {name: a for a, name in joint_actuators if name not in self.command_names}
        lower = np.full(model.nu, -np.inf)
        upper = np.full(model.nu, np.inf)
        for a in range(model.nu):
            if model.actuator_ctrllimited[a]:
                lower[a], upper[a] = model.actuator_ctrlrange[a]
            elif int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT):
                j = int(self.actuator_joint[a])
                if model.jnt_limited[j]:
                    lower[a], upper[a] = model.jnt_range[j]
        self.command_lower, self.command_upper = lower, upper
        self.hand_actuator_ids = np.array(
            [a for a, n in enumerate(self.command_names) if n not in self.joint_names], int
        )
        self.hand_actuator_names = [self.command_names[a] for a in self.hand_actuator_ids]
        self.base_body = model.body(robot.BASE_BODY).id
        self.ft = {
            side: (
                model.sensor_adr[model.sensor(robot.FT_SENSORS[side][0]).id],
                model.sensor_adr[model.sensor(robot.FT_SENSORS[side][1]).id],
                robot.FT_SITES[side],
            )
            for side in SIDES
        }
        self.touch = {
            side: (
                list(robot.TOUCH_SENSORS[side]),
                np.array([model.sensor_adr[model.sensor(n).id] for n in robot.TOUCH_SENSORS[side]]),
            )
            for side in SIDES
        }
        orientation, gyro, accelerometer = robot.IMU_SENSORS
        self.imu = ImuLayout(
            site=model.site(robot.IMU_SITE).id,
            site_name=robot.IMU_SITE,
            orientation=model.sensor_adr[model.sensor(orientation).id],
            gyro=model.sensor_adr[model.sensor(gyro).id],
            accelerometer=model.sensor_adr[model.sensor(accelerometer).id],
        )
        self.hands = {}
        for side in SIDES:
            body = model.body(robot.HAND_BODIES[side]).id
            subtree = frozenset(b for b in range(model.nbody) if self._descends(b, body))
            self.hands[side] = HandLayout(
                body=body,
                frame_site=model.site(robot.HAND_FRAME_SITES[side]).id,
                fingertip_sites=np.array([model.site(n).id for n in robot.FINGERTIP_SITES[side]]),
                marker_site=model.site(robot.MARKER_SITES[side]).id,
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
