"""Arm IK (Pinocchio, Eq 7.1/7.7) and geometric finger IK (§7.3.2) on the simulator's own model."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from services.executor.arm_ik import ArmIK
from services.executor.finger_ik import HandIK
from services.robot_sim import model as robot_model


@pytest.fixture(scope="module")
def arm_ik() -> ArmIK:
    return ArmIK("right")


@pytest.fixture(scope="module")
def hand() -> tuple[mujoco.MjModel, HandIK]:
    mj_model = robot_model.load_model()
    return mj_model, HandIK(mj_model, "right")


def test_arm_ik_reaches_reachable_poses_within_1mm_and_respects_limits(arm_ik):
    rng = np.random.default_rng(0)
    q0 = pin.neutral(arm_ik.model)
    for _ in range(15):
        q = q0.copy()
        q[arm_ik.q_index] = rng.uniform(arm_ik.lower, arm_ik.upper)
        target = arm_ik.hand_pose(q)
        result = arm_ik.solve(q0, target)
        assert result.position_error_m <= 1e-3
        assert result.orientation_error_rad <= 0.02
        assert np.all(result.joints >= arm_ik.lower) and np.all(result.joints <= arm_ik.upper)
        q[arm_ik.q_index] = result.joints
        assert np.allclose(arm_ik.hand_pose(q)[:3, 3], target[:3, 3], atol=1e-3)


def test_arm_ik_prefers_the_natural_posture_among_solutions(arm_ik):
    q0 = pin.neutral(arm_ik.model)
    q_natural = q0.copy()
    q_natural[arm_ik.q_index] = arm_ik.posture
    target = arm_ik.hand_pose(q_natural)
    result = arm_ik.solve(q0, target)
    assert result.reached()
    assert np.max(np.abs(result.joints - arm_ik.posture)) < 0.05


def test_arm_ik_reports_an_unreachable_target(arm_ik):
    q0 = pin.neutral(arm_ik.model)
    target = arm_ik.hand_pose(q0)
    target[:3, 3] += np.array([0.0, 1.5, 0.0])
    result = arm_ik.solve(q0, target, restarts=1)
    assert not result.reached()
    assert result.position_error_m > 0.5


def test_arm_ik_rejects_bad_targets(arm_ik):
    with pytest.raises(ValueError, match="4×4"):
        arm_ik.solve(pin.neutral(arm_ik.model), np.full((4, 4), np.nan))


def _fingertips(mj_model, qpos_by_joint: dict[str, float]) -> np.ndarray:
    data = mujoco.MjData(mj_model)
    for joint, value in qpos_by_joint.items():
        data.qpos[mj_model.jnt_qposadr[mj_model.joint(joint).id]] = value
    mujoco.mj_kinematics(mj_model, data)
    frame = mj_model.site(robot_model.HAND_FRAME_SITES["right"]).id
    R, p = data.site_xmat[frame].reshape(3, 3), data.site_xpos[frame]
    return np.array([R.T @ (data.site_xpos[mj_model.site(s).id] - p) for s in robot_model.FINGERTIP_SITES["right"]])


def _joints_of(actuators: dict[str, float]) -> dict[str, float]:
    joints = {}
    for actuator, value in actuators.items():
        for joint, ratio in robot_model.HAND_COUPLING["right"][actuator]:
            joints[joint] = ratio * value
    return joints


def test_finger_ik_reproduces_reachable_fingertip_targets_within_2mm(hand):
    mj_model, ik = hand
    rng = np.random.default_rng(1)
    for _ in range(10):
        actuators = {
            "Hand_Palm_2_R": rng.uniform(0.0, 0.8),
            "Thumb_R_J0": rng.uniform(0, 1.4), "Thumb_R_J1": rng.uniform(0, 1.4),
            "Index_R_J0": rng.uniform(0, 1.4), "Index_R_J1": rng.uniform(0, 1.4),
            "Middle_R_J0": rng.uniform(0, 1.4), "Middle_R_J1": rng.uniform(0, 1.4),
            "Ring_Pinkie_R": rng.uniform(0, 1.2),
        }
        targets = _fingertips(mj_model, _joints_of(actuators))
        solution = ik.solve(targets)
        assert set(solution) == set(robot_model.HAND_ACTUATORS["right"])
        reached = _fingertips(mj_model, _joints_of(solution))
        assert np.linalg.norm(reached - targets, axis=1).max() < 2e-3


def test_finger_ik_clips_to_limits_and_points_at_unreachable_targets(hand):
    mj_model, ik = hand
    far = ik.tips * 3.0
    solution = ik.solve(far)
    for name, value in solution.items():
        for joint, _ in robot_model.HAND_COUPLING["right"][name]:
            lo, hi = mj_model.jnt_range[mj_model.joint(joint).id]
            assert lo - 1e-9 <= value <= hi + 1e-9
    assert solution["Index_R_J1"] == pytest.approx(0.0, abs=1e-6)


def test_finger_ik_rejects_bad_input(hand):
    _, ik = hand
    with pytest.raises(ValueError, match="5×3"):
        ik.solve(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="finite"):
        ik.solve(np.full((5, 3), np.nan))
