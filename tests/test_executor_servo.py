"""Position-based visual servoing converges despite a camera calibration error."""

from __future__ import annotations

import numpy as np
import pytest

from services.executor.servo import PositionServo, hand_from_marker


def test_servoing_converges_from_a_3cm_offset_under_calibration_error():
    rng = np.random.default_rng(0)
    camera_bias = np.array([0.004, -0.003, 0.005])  # what the robot's eyes get wrong, the same for hand and object
    object_grasp_point = np.array([0.25, 0.55, 1.0])
    hand = object_grasp_point + np.array([0.03, 0.0, 0.0])  # the true hand starts 3 cm off
    kinematic_bias = np.array([-0.006, 0.004, 0.002])  # encoder offsets: where the robot thinks its hand is
    servo = PositionServo()
    errors = []
    for _ in range(40):
        seen_target = object_grasp_point + camera_bias + rng.normal(0, 0.0003, 3)
        seen_hand = hand + camera_bias + rng.normal(0, 0.0003, 3)
        errors.append(np.linalg.norm(object_grasp_point - hand))
        if servo.converged(seen_target, seen_hand):
            break
        command = servo.command(seen_target, seen_hand, hand + kinematic_bias)
        hand = command - kinematic_bias  # the arm reaches its kinematic command exactly
    assert errors[0] == pytest.approx(0.03)
    assert np.linalg.norm(object_grasp_point - hand) < 0.004
    assert all(b <= a + 1e-3 for a, b in zip(errors, errors[1:]))


def test_each_correction_is_bounded():
    servo = PositionServo(gain=1.0, max_step_m=0.01)
    command = servo.command(np.array([0.1, 0, 0]), np.zeros(3), np.zeros(3))
    assert np.linalg.norm(command) == pytest.approx(0.01)


def test_hand_from_marker_removes_the_rotated_offset():
    R = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    marker_in_hand = np.array([0.0, 0.045, 0.065])
    hand = np.array([0.3, 0.5, 1.0])
    assert np.allclose(hand_from_marker(hand + R @ marker_in_hand, R, marker_in_hand), hand)


@pytest.mark.parametrize("kwargs", [{"gain": 0}, {"gain": 1.5}, {"max_step_m": 0}, {"tolerance_m": -1}])
def test_invalid_servo_settings_raise(kwargs):
    with pytest.raises(ValueError):
        PositionServo(**kwargs)
