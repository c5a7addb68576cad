"""Executor adaptation: the human↔robot hand map, Eq 7.9 with s_c = u s, hand size, judgement, coupling."""

from __future__ import annotations

import numpy as np
import pytest

from grasp import objects as catalog
from grasp.humanhand import PALM_HALF_THICKNESS, REFERENCE_HAND_LENGTH
from grasp.integrate import GraspIntegrator
from grasp.reproduce import (adapt_primitive_vsg, grasp_yaws, judge_grasp, object_scale, reference_primitive_payload,
                             reference_vsg)
from grasp.vsg import grip_aperture
from services.executor.controller import ExecutorOptions, Primitive
from services.executor.embodiment import hand_embodiment


@pytest.fixture(scope="module")
def embodiment():
    return hand_embodiment("right")


def test_the_hand_map_is_one_proper_rigid_transform(embodiment):
    T = embodiment.T_human_robot
    assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3)) and np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
    # palm normal (human +x) is the robot's −x; radial (human +y, thumb side) is the robot's −y (index side)
    assert np.allclose(embodiment.to_robot(np.array([1.0, 0, 0])) - embodiment.to_robot(np.zeros(3)), [-1, 0, 0])
    assert np.allclose(embodiment.to_robot(np.array([0, 1.0, 0])) - embodiment.to_robot(np.zeros(3)), [0, -1, 0])
    assert np.allclose(embodiment.to_robot([PALM_HALF_THICKNESS, 0, 0]), embodiment.palm_centre)
    points = np.random.default_rng(0).normal(size=(10, 3))
    assert np.allclose(embodiment.to_human(embodiment.to_robot(points)), points)
    # the index fingertip of the robot lies on the radial side the human frame expects (+y)
    assert embodiment.to_human(embodiment.fingertips_open)[1, 1] > embodiment.to_human(embodiment.fingertips_open)[4, 1]


def test_hand_size_ratio_is_robot_over_reference_length(embodiment):
    assert embodiment.hand_length_m == pytest.approx(np.linalg.norm(embodiment.fingertips_open[2]))
    assert embodiment.hand_length_ratio == pytest.approx(embodiment.hand_length_m / REFERENCE_HAND_LENGTH)
    assert 0.9 < embodiment.hand_length_ratio < 1.2


@pytest.mark.parametrize("object_id,expected", [("cylinder_small", 0.75), ("cylinder_medium", 1.0), ("box_large", 1.25)])
def test_object_scale_from_the_perceived_size(object_id, expected):
    obj = catalog.get_object(object_id)
    reference = catalog.get_object(f"{obj.shape}_medium")
    assert object_scale(2 * obj.bounding_half_extents + 0.001, reference) == pytest.approx(expected, abs=0.03)
    with pytest.raises(ValueError):
        object_scale(np.array([0.1, -0.1, 0.1]), reference)


def test_adapted_vsg_moves_contacts_by_eq_7_9_and_scales_contact_stiffness_by_u_s(embodiment):
    reference = catalog.get_object("cylinder_medium")
    grasp_type = "medium_precision_wrap"
    vsg = reference_vsg(grasp_type)
    one = adapt_primitive_vsg(vsg, reference, grasp_type, 1.0, 1.0)
    annotated = reference.grasps[grasp_type].rest_positions_hand
    assert np.allclose(one.contacts[one.fingers_involved], annotated[one.fingers_involved])
    big = adapt_primitive_vsg(vsg, reference, grasp_type, 1.25, embodiment.hand_length_ratio)
    assert big.contact_scale == pytest.approx(one.contact_scale * 1.25)  # s_c = u s, u = 2, relative to s = 1
    assert one.contact_scale == pytest.approx(vsg.contact_scale * 2.0)
    involved = big.fingers_involved
    spread_one = np.linalg.norm(one.contacts[involved] - one.object_centre, axis=1)
    spread_big = np.linalg.norm(big.contacts[involved] - big.object_centre, axis=1)
    assert np.allclose(spread_big, 1.25 * spread_one)
    # the scaled contacts equal the catalog's own annotation of the large cylinder (Eq 7.9 there too)
    large = catalog.get_object("cylinder_large").grasps[grasp_type].rest_positions_hand
    assert np.allclose(big.contacts[involved], large[involved], atol=1e-9)
    assert np.allclose(big.stabilisation_max, embodiment.hand_length_ratio * one.stabilisation_max)


def test_box_yaws_respect_the_footprint_symmetry():
    assert len(grasp_yaws("cylinder", np.zeros(3))) == 16
    assert np.allclose(grasp_yaws("box", np.array([0.03, 0.03, 0.05])), [0, np.pi / 2, np.pi, 3 * np.pi / 2])
    assert np.allclose(grasp_yaws("box", np.array([0.03, 0.05, 0.05])), [0, np.pi])


def test_judgement_needs_opposing_contacts_and_the_objects_weight():
    involved = np.array([True, True, True, False, False])
    touching = {"thumb": 2.0, "index": 1.0, "middle": 0.0}
    lifted = judge_grasp(touching, involved, False, np.zeros(3), np.array([0, 0, 2.8]), 0.277)
    assert lifted.success and lifted.touching == ("thumb", "index")
    assert not judge_grasp({"index": 1.0}, involved, False, np.zeros(3), np.array([0, 0, 2.8]), 0.277).success
    assert "thumb" in judge_grasp({"index": 1.0}, involved, False, np.zeros(3), np.array([0, 0, 2.8]), 0.277).reason
    empty = judge_grasp(touching, involved, False, np.zeros(3), np.array([0, 0, 0.2]), 0.277)
    assert not empty.success and "does not feel" in empty.reason
    turned = judge_grasp(touching, involved, False, np.zeros(3), np.array([2.8, 0, -0.2]), 0.277)
    assert not turned.success and "does not feel" in turned.reason


def test_the_distance_coupling_keeps_the_aperture_open_while_the_hand_is_far(embodiment):
    reference = catalog.get_object("cylinder_medium")
    grasp_type = "medium_precision_wrap"
    vsg = adapt_primitive_vsg(reference_vsg(grasp_type), reference, grasp_type, 1.0, embodiment.hand_length_ratio)
    start = embodiment.to_human(embodiment.fingertips_open)
    apertures = {}
    for gain in (None, "default"):
        integrator = GraspIntegrator(vsg, start, duration=3.0, dt=0.01, coupling_gain=gain)
        integrator.set_hand_object_distance(0.10)  # servoing: the hand is still 10 cm from its grasp pose
        integrator.run(300)
        apertures[gain] = float(grip_aperture(integrator.fingertips, vsg.fingers_involved))
    closed = float(grip_aperture(vsg.contacts, vsg.fingers_involved))
    assert apertures[None] == pytest.approx(closed, abs=0.005)  # without coupling: closed on schedule
    assert apertures["default"] > closed + 0.005  # with coupling: still open
    integrator = GraspIntegrator(vsg, start, duration=3.0, dt=0.01, coupling_gain="default")
    integrator.set_hand_object_distance(0.0)
    integrator.run(300)
    assert float(grip_aperture(integrator.fingertips, vsg.fingers_involved)) == pytest.approx(closed, abs=0.005)


def test_reference_payload_round_trips_as_a_primitive():
    payload = reference_primitive_payload("tripod")
    primitive = Primitive.from_payload("tripod-ref", payload)
    assert primitive.grasp_type == "tripod" and primitive.vsg == reference_vsg("tripod")
    with pytest.raises(ValueError, match="unusable payload"):
        Primitive.from_payload("broken", {"vsg": {}})


def test_options_are_frozen_defaults():
    options = ExecutorOptions()
    assert options.servo and options.coupling and options.lift_m == pytest.approx(0.10) and options.hold_s == 2.0
