"""The cameras' tilt corrected by the head IMU (services/perception/head_tilt.py)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from services.perception.head_tilt import DOWN, HeadTilt, tilt_correction
from services.robot_sim import model as robot_model
from services.robot_sim.injection import ErrorLevels
from services.robot_sim.simulator import SimConfig, Simulator


def rot(axis: str, degrees: float) -> np.ndarray:
    return Rotation.from_euler(axis, degrees, degrees=True).as_matrix()


def test_the_tilt_correction_undoes_a_turn_about_a_horizontal_axis_and_leaves_a_turn_about_the_vertical():
    R_true = rot("zyx", [30.0, 10.0, -20.0])
    C = tilt_correction(rot("x", 2.0) @ R_true, R_true)
    assert np.allclose(C, rot("x", -2.0), atol=1e-9)
    assert np.allclose(tilt_correction(rot("z", 3.0) @ R_true, R_true), np.eye(3), atol=1e-9), \
        "gravity does not see a turn about the vertical"
    believed = rot("y", -1.5) @ rot("x", 1.0) @ R_true
    C = tilt_correction(believed, R_true)
    assert np.allclose(C @ believed @ R_true.T @ DOWN, DOWN, atol=1e-9)
    assert abs(np.radians(2.0) - np.linalg.norm(Rotation.from_matrix(C).as_rotvec())) < np.radians(0.3)


def tilt_deg(T_believed: np.ndarray, T_true: np.ndarray) -> float:
    """The angle (deg) between gravity as the believed and as the true camera pose see it."""
    E = T_believed[:3, :3] @ T_true[:3, :3].T
    return float(np.degrees(np.arccos(np.clip((E @ DOWN) @ DOWN, -1, 1))))


@pytest.fixture(scope="module")
def sim():
    levels = ErrorLevels(encoder_offset_std_rad=np.radians(1.0), camera_rotation_rad=np.radians(1.0), seed=4)
    s = Simulator(SimConfig(objects=("cylinder_medium",), errors=levels))
    s.reset(seed=4)
    yield s
    s.close()


def test_the_imu_removes_the_tilt_of_the_hip_neck_and_head_errors(sim):
    names = sim.layout.joint_names
    eyes = np.isin(names, robot_model.EYE_JOINTS)
    sim.errors.encoder_offsets[eyes] = 0.0  # the eye joints lie beyond the IMU: it cannot see their offsets
    readings = dict(zip(sim.joint_state().names, sim.joint_state().position))
    frames = {f"{f.eye}_{f.kind}": f for f in sim.camera_set()}
    base = np.linalg.inv(robot_model.base_pose(sim.data))
    truth = {name: base @ sim.true_camera_pose(name) for name in frames}
    before = [tilt_deg(f.T_base_cam, truth[name]) for name, f in frames.items()]
    assert min(before) > 1.0, "hip, neck and head errors tilt the cameras by degrees"
    corrected = HeadTilt().correct(frames, sim.imu().orientation, readings)
    after = [tilt_deg(f.T_base_cam, truth[name]) for name, f in corrected.items()]
    assert max(after) < 0.1
    for name, f in corrected.items():  # one turn for all: the stereo geometry stays
        relative = np.linalg.inv(corrected["left_wide"].T_base_cam) @ f.T_base_cam
        assert np.allclose(relative, np.linalg.inv(frames["left_wide"].T_base_cam) @ frames[name].T_base_cam, atol=1e-9)


def test_without_the_eye_readings_the_frames_stay(sim):
    frames = {f"{f.eye}_{f.kind}": f for f in sim.camera_set()}
    assert HeadTilt().correct(frames, sim.imu().orientation, {"Neck_1_Pitch": 0.0}) is frames
