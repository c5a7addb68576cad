"""The disc pinch and the sphere power grasp of ARMAR-IIIb's hand (services/executor/placement.py), and
those grasps on the simulator."""

from __future__ import annotations

import numpy as np
import pytest

from grasp import objects as catalog
from grasp.reproduce import reference_primitive_payload
from services.executor.controller import GraspController, Primitive, RobotModel
from services.executor.placement import FINGERTIP_RADIUS_M, SPHERE_CLEARANCE_M, disc_pinch, sphere_power
from services.executor.simdrive import EmulatedCameras, run_grasp
from services.robot_sim.injection import ErrorLevels
from services.robot_sim.simulator import SimConfig, Simulator


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel("right")


@pytest.mark.parametrize("scale", [0.75, 1.0, 1.25])
def test_the_pinch_puts_thumb_index_and_middle_on_opposite_rims_above_the_table(robot, scale):
    radius, thickness = 0.05 * scale, 0.025 * scale
    pinch = disc_pinch(robot.hand, robot.embodiment, radius, thickness)
    T = pinch.T_object_hand
    assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3)) and np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
    # the contacts lie on the rim (of the digits whose plane cuts the disc: on the small disc the
    # pinkie's passes beside it), the thumb's on the near side, the fingers' on the far side
    assert np.allclose(np.linalg.norm(pinch.contacts[:3, :2], axis=1), radius)
    assert pinch.contacts[0, 0] < 0 and np.all(pinch.contacts[1:3, 0] > 0)
    assert np.all(np.abs(pinch.contacts[:, 2]) <= thickness / 2)
    # the finger IK reaches the thumb, index and middle contacts (ring and pinkie are shorter)
    targets = (pinch.contacts - T[:3, 3]) @ T[:3, :3]
    reached = robot.hand.fingertips(robot.hand.solve(targets, involved=np.ones(5, bool)))
    assert np.allclose(np.linalg.norm(reached - targets, axis=1), pinch.miss_m)
    assert np.all(pinch.miss_m[:3] < 0.002)
    # neither the open hand nor the hand at its contacts reaches into the table
    for tips in (robot.embodiment.fingertips_open, reached):
        assert np.all((tips @ T[:3, :3].T + T[:3, 3])[:, 2] > -thickness / 2 + FINGERTIP_RADIUS_M)


def _grasp_and_lift(robot, object_id: str, grasp_type: str, reference_id: str):
    """Grasp ``object_id`` with the reference primitive in the simulator core (encoder offsets, F/T
    noise, a camera bias); the result and how far the object rose (m, ground truth)."""
    levels = ErrorLevels(encoder_offset_std_rad=np.radians(1.0), ft_noise_std=0.05, seed=3)
    sim = Simulator(SimConfig(cameras=(), objects=(object_id,), errors=levels))
    try:
        sim.reset()
        z0 = sim.object_pose(object_id)[2, 3]
        controller = GraspController(robot, Primitive.from_payload(grasp_type, reference_primitive_payload(grasp_type)),
                                     catalog.get_object(object_id), catalog.get_object(reference_id), grasp_type)
        out = run_grasp(sim, controller, EmulatedCameras(camera_bias=[0.004, -0.003, 0.002], seed=2), object_id)
        return out, sim.object_pose(object_id)[2, 3] - z0
    finally:
        sim.close()


def test_a_medium_disc_is_pinched_and_lifted(robot):
    out, rise = _grasp_and_lift(robot, "disc_medium", "circular_disk", "disc_medium")
    assert out.success, out.reason
    assert rise > 0.05  # ground truth: the disc left the table with the hand
    assert {"thumb", "index", "middle"} <= set(out.detail["touching"])


@pytest.mark.parametrize("scale", [0.75, 1.0, 1.25])
def test_the_sphere_power_grasp_holds_it_below_the_equator_from_both_sides_above_the_table(robot, scale):
    radius = 0.04 * scale
    grasp = sphere_power(robot.hand, robot.embodiment, radius)
    T = grasp.T_object_hand
    assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3)) and np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
    # thumb, index and middle on the sphere below its equator, the thumb opposite the fingers
    assert np.allclose(np.linalg.norm(grasp.contacts[:3], axis=1), radius)
    assert np.all(grasp.contacts[:3, 2] < -0.15 * radius)  # the contact normals carry its weight
    assert grasp.contacts[0, 0] < 0 and np.all(grasp.contacts[1:3, 0] > 0)
    targets = (grasp.contacts - T[:3, 3]) @ T[:3, :3]
    reached = robot.hand.fingertips(robot.hand.solve(targets, involved=np.ones(5, bool)))
    assert np.all(grasp.miss_m[:3] < 0.002)
    # the open hand and the hand at its contacts stay above the table; the palm stays outside the sphere
    for tips in (robot.embodiment.fingertips_open, reached):
        assert np.all((tips @ T[:3, :3].T + T[:3, 3])[:, 2] > -radius + FINGERTIP_RADIUS_M)
    palm = T[:3, :3] @ robot.embodiment.palm_centre + T[:3, 3]
    assert np.linalg.norm(palm) > radius + 0.5 * SPHERE_CLEARANCE_M and palm[2] > 0


def test_a_small_sphere_is_held_in_a_power_grasp_with_the_thumb_and_lifted(robot):
    """Before the sphere placement the annotated pose put the open thumb on the table beside the
    sphere: its tactile fired from the table and the sphere stayed behind (no thumb contact)."""
    out, rise = _grasp_and_lift(robot, "sphere_small", "spherical_power", "sphere_medium")
    assert out.success, out.reason
    assert rise > 0.05
    assert "thumb" in out.detail["touching"]
