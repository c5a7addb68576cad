"""The head's tilt from its IMU: a correction of the believed camera poses against gravity.

The robot computes its camera poses from encoder readings through the hip, neck and head
kinematics. An offset in any of these encoders (robot_sim's error injection draws σ = 1° per
joint), and the head's own calibration error, turn every camera by the sum of them: measured
over the service stack, a 3.5° turn (3.2° of it about a horizontal axis). Such a common turn moves
the object and the wrist marker alike, but not by the same amount: their difference, which the
executor's servo acts on, turns with it, and at the 12–15 cm between the object's centre and the
wrist marker at the close a 3.5° turn puts the hand 8 mm beside its grasp pose.

The head carries an IMU (robot_sim's ``head_imu`` site on the head, before the eye tilt and the
eye pans), whose orientation tells where gravity points in the head independently of the
encoders. The camera poses as believed, with the IMU's pose in each camera from the robot's
model and the eye joints' readings, give where the robot believes gravity points in its head;
:func:`tilt_correction` is the smallest turn (about a horizontal axis) that takes the believed
direction onto the measured one, and :class:`HeadTilt` turns every camera of a set by it about
their centre. A turn about the vertical leaves gravity as it is and stays uncorrected.
"""

from __future__ import annotations

from dataclasses import replace
from collections.abc import Mapping

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from proto import CameraFrame
from services.robot_sim import model as robot_model

DOWN = np.array([0.0, 0.0, -1.0])
"""Gravity's direction in the base frame (the platform drives on the floor: its z axis is the world's)."""


def tilt_correction(R_base_imu_believed: np.ndarray, R_world_imu_measured: np.ndarray) -> np.ndarray:
    """The rotation C (3×3, base frame) that makes the believed IMU orientation agree with the
    measured one about gravity: C maps the measured down direction, expressed in the base frame
    through the believed orientation, onto the base's down (:data:`DOWN`); the smallest such
    rotation, about a horizontal axis."""
    down_imu = np.asarray(R_world_imu_measured, float).T @ DOWN
    believed_down = np.asarray(R_base_imu_believed, float) @ down_imu
    axis = np.cross(believed_down, DOWN)
    sin, cos = float(np.linalg.norm(axis)), float(believed_down @ DOWN)
    if sin < 1e-12:
        return np.eye(3)
    return Rotation.from_rotvec(axis / sin * np.arctan2(sin, cos)).as_matrix()


def turned_about(T_base_cam: np.ndarray, C: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """The camera pose turned by C (base frame) about ``centre`` (base frame, m)."""
    T = np.array(T_base_cam, float)
    T[:3, :3] = C @ T[:3, :3]
    T[:3, 3] = centre + C @ (T[:3, 3] - centre)
    return T


class HeadTilt:
    """Corrects a camera set's believed poses by the head IMU (see the module docstring)."""

    reference_camera = "left_wide"

    def __init__(self) -> None:
        self.model = robot_model.load_model()
        self.data = mujoco.MjData(self.model)
        self.correction = np.eye(3)
        """The last correction applied (base frame)."""

    def imu_in_camera(self, camera: str, joints: Mapping[str, float]) -> np.ndarray:
        """R_cam_imu (3×3): the IMU's orientation in ``camera``'s (OpenCV) frame, from the
        robot's model and the eye joints' readings (the joints between the head and the camera)."""
        for name in robot_model.EYE_JOINTS:
            if name in joints:
                self.data.qpos[self.model.joint(name).qposadr[0]] = joints[name]
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        T_world_cam = robot_model.camera_pose_opencv(self.data, camera)
        R_world_imu = self.data.site(robot_model.IMU_SITE).xmat.reshape(3, 3)
        return T_world_cam[:3, :3].T @ R_world_imu

    def correct(self, frames: dict[str, CameraFrame], imu_orientation_wxyz: np.ndarray,
                joints: Mapping[str, float]) -> dict[str, CameraFrame]:
        """``frames`` turned by the IMU's tilt correction about the cameras' centre; as they are
        without the reference camera or the eye joints' readings."""
        reference = frames.get(self.reference_camera)
        if reference is None or not all(name in joints for name in robot_model.EYE_JOINTS):
            return frames
        w, x, y, z = np.asarray(imu_orientation_wxyz, float)
        R_world_imu = Rotation.from_quat([x, y, z, w]).as_matrix()
        R_base_imu = reference.T_base_cam[:3, :3] @ self.imu_in_camera(self.reference_camera, joints)
        self.correction = C = tilt_correction(R_base_imu, R_world_imu)
        centre = np.mean([f.T_base_cam[:3, 3] for f in frames.values()], axis=0)
        return {name: replace(f, T_base_cam=turned_about(f.T_base_cam, C, centre)) for name, f in frames.items()}
