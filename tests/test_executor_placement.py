"""The disc pinch of ARMAR-IIIb's hand (services/executor/placement.py) and a disc grasp on the simulator."""

from __future__ import annotations

import numpy as np
import pytest

from grasp import objects as catalog
from grasp.reproduce import reference_primitive_payload
from services.executor.controller import GraspController, Primitive, RobotModel
from services.executor.placement import FINGERTIP_RADIUS_M, disc_pinch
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


def test_a_medium_disc_is_pinched_and_lifted(robot):
    object_id, grasp_type = "disc_medium", "circular_disk"
    levels = ErrorLevels(encoder_offset_std_rad=np.radians(1.0), ft_noise_std=0.05, seed=3)
    sim = Simulator(SimConfig(cameras=(), objects=(object_id,), errors=levels))
    try:
        sim.reset()
        z0 = sim.object_pose(object_id)[2, 3]
        obj = catalog.get_object(object_id)
        controller = GraspController(robot, Primitive.from_payload(grasp_type, reference_primitive_payload(grasp_type)),
                                     obj, obj, grasp_type)
        out = run_grasp(sim, controller, EmulatedCameras(camera_bias=[0.004, -0.003, 0.002], seed=2), object_id)
        assert out.success, out.reason
        assert sim.object_pose(object_id)[2, 3] - z0 > 0.05  # ground truth: the disc left the table with the hand
        assert {"thumb", "index", "middle"} <= set(out.detail["touching"])
    finally:
        sim.close()
