"""ARMAR-IIIb's own placements (services/executor/placement.py): the disc pinch, the sphere power grasp,
the cylinder wrap clear of the table, fingertip grasps across the grip line; and those grasps on the
simulator."""

from __future__ import annotations

import numpy as np
import pytest

from grasp import objects as catalog
from grasp.reproduce import reference_primitive_payload
from services.executor.controller import GraspController, Primitive, RobotModel
from grasp.reproduce import scaled_annotation
from services.executor.placement import (FINGERTIP_RADIUS_M, SPHERE_CLEARANCE_M, TABLE_CLEARANCE_M, cylinder_wrap,
                                         disc_pinch, grip_line_lateral, sphere_power)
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


def _controller(robot, object_id: str, grasp_type: str, reference_id: str) -> GraspController:
    return GraspController(robot, Primitive.from_payload(grasp_type, reference_primitive_payload(grasp_type)),
                           catalog.get_object(object_id), catalog.get_object(reference_id), grasp_type)


def _grasp_and_lift(robot, object_id: str, grasp_type: str, reference_id: str, max_s: float = 30.0):
    """Grasp ``object_id`` with the reference primitive in the simulator core (encoder offsets, F/T
    noise, a camera bias); the result and how far the object rose (m, ground truth). With a short
    ``max_s`` the grasp is cut off (``TimeoutError``) after its plan."""
    levels = ErrorLevels(encoder_offset_std_rad=np.radians(1.0), ft_noise_std=0.05, seed=3)
    sim = Simulator(SimConfig(cameras=(), objects=(object_id,), errors=levels))
    try:
        sim.reset()
        z0 = sim.object_pose(object_id)[2, 3]
        controller = _controller(robot, object_id, grasp_type, reference_id)
        out = run_grasp(sim, controller, EmulatedCameras(camera_bias=[0.004, -0.003, 0.002], seed=2), object_id,
                        max_s=max_s)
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


def _lowest_point(embodiment, T: np.ndarray) -> float:
    """The lowest point of the open hand's body at hand pose ``T`` (z, m)."""
    return float(np.min((embodiment.body_points @ T[:3, :3].T + T[:3, 3])[:, 2] - embodiment.body_radii))


@pytest.mark.parametrize("scale", [0.75, 1.0, 1.25])
def test_the_heavy_wrap_of_a_cylinder_keeps_the_palm_on_its_side_and_the_hand_above_the_table(robot, scale):
    """The annotated wrap stood the proximal palm (palm 1) 29 mm deep in the table on the small
    cylinder: the hand stopped 27 mm short of its grasp pose and found no thumb contact."""
    reference = catalog.get_object("cylinder_medium")
    height, embodiment = 0.12 * scale, robot.embodiment
    annotated = embodiment.robot_hand_pose(scaled_annotation(reference, "heavy_power_wrap", scale).hand_pose)
    T = cylinder_wrap(embodiment, annotated, height)
    assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3)) and np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
    if scale == 0.75:
        assert _lowest_point(embodiment, annotated) < -height / 2 - 0.02
    assert _lowest_point(embodiment, T) == pytest.approx(-height / 2 + TABLE_CLEARANCE_M, abs=1e-6)
    # the palm still faces the cylinder's axis from as far (it turned in its own plane and rose along the axis)
    palm, palm_before = (M[:3, :3] @ embodiment.palm_centre + M[:3, 3] for M in (T, annotated))
    assert np.linalg.norm(palm[:2]) == pytest.approx(np.linalg.norm(palm_before[:2]), abs=1e-9)
    assert np.allclose(T[:3, 0], annotated[:3, 0])
    # the thumb's plane cuts the cylinder's side below its top rim, not over it
    thumb = T[:3, :3] @ robot.hand.chains["thumb"].origin + T[:3, 3]
    assert thumb[2] < height / 2 - FINGERTIP_RADIUS_M - 0.005


def test_a_wrap_whose_hand_clears_the_table_keeps_its_annotated_pose(robot):
    reference = catalog.get_object("cylinder_medium")
    annotated = robot.embodiment.robot_hand_pose(scaled_annotation(reference, "medium_precision_wrap", 1.0).hand_pose)
    assert _lowest_point(robot.embodiment, annotated) > -0.06 + TABLE_CLEARANCE_M
    assert np.allclose(cylinder_wrap(robot.embodiment, annotated, 0.12), annotated)


def test_a_small_cylinder_is_held_in_a_heavy_wrap_and_lifted(robot):
    out, rise = _grasp_and_lift(robot, "cylinder_small", "heavy_power_wrap", "cylinder_medium")
    assert out.success, out.reason
    assert rise > 0.05
    assert "thumb" in out.detail["touching"]


def test_the_grip_line_runs_from_the_thumb_to_the_middle_of_the_involved_fingers(robot):
    y = {d: robot.hand.chains[d].origin[1] for d in robot.hand.chains}
    pinch = grip_line_lateral(robot.hand, np.array([True, True, False, False, False]))
    assert pinch == pytest.approx(0.5 * (y["thumb"] + y["index"]))
    everything = grip_line_lateral(robot.hand, np.ones(5, bool))
    assert everything == pytest.approx(0.5 * (y["thumb"] + np.mean([y["index"], y["middle"], y["ring"], y["pinkie"]])))
    with pytest.raises(ValueError):
        grip_line_lateral(robot.hand, np.array([True, False, False, False, False]))


@pytest.mark.parametrize("grasp_type,digits", [("pinch", ("thumb", "index")), ("thumb_4_finger", ("thumb", "middle"))])
def test_a_fingertip_grasp_of_the_small_box_puts_its_centre_on_the_grip_line(robot, grasp_type, digits):
    """The annotated pose centres the object on the human palm, on this hand 33 mm beside its thumb
    for the thumb-4-finger grasp of the box: the thumb missed the small box (22.5 mm half width)."""
    controller = _controller(robot, "box_small", grasp_type, "box_medium")
    levels = ErrorLevels(encoder_offset_std_rad=np.radians(1.0), seed=3)
    sim = Simulator(SimConfig(cameras=(), objects=("box_small",), errors=levels))
    try:
        sim.reset()
        with pytest.raises(TimeoutError):  # cut off in the move to the pre-grasp pose, the plan made
            run_grasp(sim, controller, EmulatedCameras(seed=2), "box_small", max_s=1.0)
    finally:
        sim.close()
    assert controller.phase == "ready"
    centre = np.linalg.inv(controller.goal_robot) @ np.append(controller.object_pose[:3, 3], 1.0)
    assert centre[1] == pytest.approx(grip_line_lateral(robot.hand, controller.vsg.fingers_involved), abs=1e-9)
    half = catalog.get_object("box_small").dimensions["half_extents"][0]
    for digit in digits:  # each digit's plane cuts the box's faces, not beside them
        assert abs(robot.hand.chains[digit].origin[1] - centre[1]) < half - 0.5 * FINGERTIP_RADIUS_M


@pytest.mark.parametrize("grasp_type,digits", [("pinch", {"thumb", "index"}), ("thumb_4_finger", {"thumb", "middle"})])
def test_the_small_box_is_held_between_thumb_and_fingers_and_lifted(robot, grasp_type, digits):
    out, rise = _grasp_and_lift(robot, "box_small", grasp_type, "box_medium")
    assert out.success, out.reason
    assert rise > 0.05
    assert digits <= set(out.detail["touching"])
