"""Adaptation of primitives (thesis §7.5, §8.4.2, §8.5.2) and the fingertip-DMP baseline."""

import numpy as np
import pytest

from grasp import taxonomy as tx
from grasp.adapt import (
    adapt_contacts, adapt_to_hand_size, adapt_to_object_pose, adapt_to_scale, scale_contacts,
)
from grasp.baseline import FingertipDMPs
from grasp.dmp import DMP, QuaternionDMP
from grasp.integrate import integrate_grasp
from grasp.vsg import FINGER_SPRING_PAIRS, grip_aperture, vsg_acceleration


def test_eq_7_9_moves_contacts_along_the_ray_from_the_centre():
    c = np.array([0.1, 0.0, 0.0])
    contacts = np.array([[0.1, 0.02, 0.0], [0.13, 0.0, 0.04]])
    out = scale_contacts(contacts, c, 1.5)
    assert np.allclose(out, c + 1.5 * (contacts - c))


@pytest.mark.parametrize("scale", [0.5, 1.25])
def test_scale_adaptation_scales_lengths_and_keeps_the_grasp_an_equilibrium(scale):
    p = tx.reference_parameters("tripod")
    q = adapt_to_scale(p, scale)
    inv = p.fingers_involved
    for m, (i, j) in enumerate(FINGER_SPRING_PAIRS):
        if inv[i] and inv[j]:
            assert q.finger_lengths[m] == pytest.approx(scale * p.finger_lengths[m])
    assert np.allclose(q.preshape_lengths, scale * p.preshape_lengths)
    assert q.contact_scale == pytest.approx(2.0 * scale)
    assert np.allclose(q.contact_constants, 2.0 * scale * p.contact_constants)
    assert np.allclose(q.contacts[~inv], p.contacts[~inv])
    assert grip_aperture(q.contacts, inv) == pytest.approx(scale * grip_aperture(p.contacts, inv))
    acc = vsg_acceleration(q.contacts, np.zeros((5, 3)), q.t_end, q)
    assert np.abs(acc).max() < 1e-9


def test_larger_objects_give_larger_apertures_and_the_grasp_reaches_the_new_contacts():
    ref = tx.reference_grasp("prismatic_wrap")
    p = tx.reference_parameters("prismatic_wrap")
    apertures = []
    for s in (0.75, 1.0, 1.25):
        q = adapt_to_scale(p, s)
        tr = integrate_grasp(q, ref.start, duration=2.0)
        apertures.append(grip_aperture(tr.fingertips, q.fingers_involved).max())
        assert np.linalg.norm(tr.fingertips[-1] - q.contacts, axis=1).max() < 1e-3
    assert apertures[0] < apertures[1] < apertures[2]


def test_new_contact_points_are_reached():
    ref = tx.reference_grasp("pinch")
    p = tx.reference_parameters("pinch")
    new = p.contacts.copy()
    new[0] += [0.0, 0.01, -0.005]
    new[1] += [0.005, -0.01, 0.0]
    q = adapt_contacts(p, new)
    tr = integrate_grasp(adapt_to_scale(q, 1.0), ref.start, duration=2.0)
    assert np.linalg.norm(tr.fingertips[-1, :2] - new[:2], axis=1).max() < 1e-3


def test_hand_size_scales_the_stabilisation_springs():
    p = tx.reference_parameters("spherical_power")
    q = adapt_to_hand_size(p, 1.1)
    assert np.allclose(q.stabilisation_lengths, 1.1 * p.stabilisation_lengths)
    assert np.allclose(q.stabilisation_min, 1.1 * p.stabilisation_min)
    assert np.allclose(q.stabilisation_max, 1.1 * p.stabilisation_max)
    assert np.allclose(q.finger_lengths, p.finger_lengths)


def test_object_pose_sets_the_dmp_goals():
    hand, orient = DMP(3), QuaternionDMP()
    adapt_to_object_pose(hand, orient, [0.5, 0.1, 1.0], [0.0, 1.0, 0.0, 0.0])
    assert np.allclose(hand.goal, [0.5, 0.1, 1.0]) and np.allclose(orient.goal, [0, 1, 0, 0])


def test_adaptation_rejects_bad_input():
    p = tx.reference_parameters("pinch")
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError):
            adapt_to_scale(p, bad)
    with pytest.raises(ValueError):
        adapt_to_hand_size(p, 0.0)
    with pytest.raises(ValueError):
        adapt_contacts(p, np.zeros((4, 3)))
    with pytest.raises(ValueError):
        adapt_to_object_pose(DMP(3), None, [0, 0, 0], [1, 0, 0, 0])


def test_fingertip_dmp_baseline_learns_adapts_goals_and_treats_fingers_independently():
    ref = tx.reference_grasp("spherical_precision")
    demo = integrate_grasp(adapt_to_scale(tx.reference_parameters("spherical_precision"), 1.0),
                           ref.start, duration=2.0)
    base = FingertipDMPs(10).fit(demo.times, demo.fingertips)
    assert base.dmp.weights.shape == (15, 10)  # 150 parameters (§8.3.1)
    _, out = base.rollout(0.01)
    assert np.sqrt(np.mean(np.sum((out - demo.fingertips) ** 2, axis=2))) < 0.01
    goals = base.goals + 0.01
    base.set_goals(goals)
    _, moved = base.rollout(0.01, duration=4.0)
    assert np.linalg.norm(moved[-1] - goals, axis=1).max() < 1e-3
    push = np.zeros((400, 5, 3))
    push[100:150, 0, 0] = 5.0
    _, pushed = base.rollout(0.01, duration=4.0, external=push)
    assert np.abs(pushed[:, 1:] - moved[:, 1:]).max() == 0.0  # other fingertips unaffected
    assert np.abs(pushed[:, 0] - moved[:, 0]).max() > 0.01
