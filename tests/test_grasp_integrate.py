"""Coupled integration (Eq 4.26-4.31, 7.10): RK4 kernel, phase coupling, distance coupling."""

import numpy as np
import pytest

from grasp import taxonomy as tx
from grasp.adapt import adapt_to_scale
from grasp.coupling import distance_coupling_force, hand_object_distance, vsg_time_from_phase
from grasp.dmp import DMP, QuaternionDMP
from grasp.integrate import GraspIntegrator, integrate_grasp, rk4_step
from grasp.vsg import vsg_acceleration


def _setup(type_id="tripod", scale=1.0):
    return adapt_to_scale(tx.reference_parameters(type_id), scale), tx.reference_grasp(type_id)


def test_compiled_kernel_equals_the_numpy_model():
    p, ref = _setup("spherical_power")
    dt = 0.01
    # duration = t_end: no temporal scaling, VSG time = clock time
    gi = GraspIntegrator(p, ref.start, duration=p.t_end, dt=dt, substeps=1)
    rng = np.random.default_rng(1)
    ext = rng.normal(0, 0.5, (300, 5, 3))
    traj = gi.run(300, external=ext)
    y = np.concatenate([ref.start.ravel(), np.zeros(15)])
    for k in range(300):
        f = lambda t, z, e=ext[k]: np.concatenate(
            [z[15:], vsg_acceleration(z[:15].reshape(5, 3), z[15:].reshape(5, 3), t, p, e).ravel()]
        )
        y = rk4_step(f, k * dt, y, dt)
    assert np.allclose(traj.fingertips[-1], y[:15].reshape(5, 3), atol=1e-8)


def test_stepping_tick_by_tick_equals_a_whole_run_with_changing_inputs():
    p, ref = _setup("pinch")
    hand = DMP(3, 10, start=[0.3, -0.3, 0.9], goal=[0.5, 0.0, 1.0], weights=np.ones((3, 10)))
    orient = QuaternionDMP(10, goal=[0.0, 0.0, 0.0, 1.0])
    ext = np.random.default_rng(2).normal(0, 1.0, (200, 5, 3))
    a = GraspIntegrator(p, ref.start, duration=2.0, hand=hand, orientation=orient, coupling_gain="default")
    whole_1 = a.run(120, external=ext[:120])
    a.set_hand_goal([0.55, 0.05, 1.0])
    whole_2 = a.run(80, external=ext[120:])
    b = GraspIntegrator(p, ref.start, duration=2.0, hand=hand, orientation=orient, coupling_gain="default")
    b.set_hand_goal([0.5, 0.0, 1.0])
    ticks = []
    for k in range(200):
        if k == 120:
            b.set_hand_goal([0.55, 0.05, 1.0])
        ticks.append(b.step(ext[k]))
    assert np.array_equal(np.array(ticks[:120]), whole_1.fingertips[1:])
    assert np.array_equal(np.array(ticks[120:]), whole_2.fingertips[1:])
    assert np.array_equal(a.hand_orientation, b.hand_orientation)
    assert a.time == b.time == pytest.approx(2.0)


def test_phase_driven_vsg_reaches_its_equilibrium_when_the_dmp_reaches_its_goal():
    p, ref = _setup("tripod")
    trajectories = []
    t = np.linspace(0.0, 1.0, 101)
    mj = 10 * t**3 - 15 * t**4 + 6 * t**5
    demo = np.array([0.3, -0.3, 0.9]) + np.outer(mj, [0.2, 0.3, 0.1])
    for duration in (1.0, 3.0):
        hand = DMP(3, 10).fit(t, demo)
        g = GraspIntegrator(p, ref.start, duration=duration, dt=duration / 200, hand=hand)
        tr = g.run()
        trajectories.append(tr)
        goal_error = np.linalg.norm(tr.hand_position - [0.5, 0.0, 1.0], axis=1)
        contact_error = np.linalg.norm(tr.fingertips - p.contacts, axis=2)[:, p.fingers_involved].max(axis=1)
        assert goal_error[-1] < 0.005 and contact_error[-1] < 0.001
        # neither has arrived at 80 % of the movement
        k = int(0.8 * 200)
        assert goal_error[k] > 0.01 and contact_error[k] > 0.005
        assert g.vsg_time == pytest.approx(p.t_end, rel=1e-6)
    # one phase drives both: in normalised time the fingertips move identically
    assert np.allclose(trajectories[0].fingertips, trajectories[1].fingertips, atol=1e-9)
    assert np.allclose(trajectories[0].phase, trajectories[1].phase)


def test_vsg_time_from_phase_inverts_the_canonical_system():
    alpha, t_end = 4.6, 8.0
    t = np.linspace(0, t_end, 9)
    s = np.exp(-alpha * t / t_end)
    assert np.allclose(vsg_time_from_phase(s, t_end, alpha), t)


def test_distance_coupling_force_keeps_the_thumb_ratio_and_vanishes_at_the_goal():
    p, _ = _setup("tripod")
    x = p.contacts + 0.01
    f = distance_coupling_force(x, p.contacts, p.contact_constants, 0.2)
    norms = np.linalg.norm(f, axis=1)
    kc = p.contact_constants
    assert np.allclose(norms[:3], kc[:3] * 0.2)
    assert np.allclose(norms[3:], 0.0)  # uninvolved fingers
    assert np.all(np.sum(f * (x - p.contacts), axis=1)[:3] > 0)  # away from the contacts
    assert np.allclose(distance_coupling_force(x, p.contacts, kc, 0.0), 0.0)
    assert hand_object_distance([0.1, 0.2, 0.3], [0.1, 0.2, 0.0]) == pytest.approx(0.3)


def test_coupling_keeps_fingers_open_while_the_hand_is_far_and_vanishes_at_the_goal():
    p, ref = _setup("spherical_precision")

    def run(coupled, distance=None):
        hand = DMP(3, 10, start=[0.2, -0.4, 0.9], goal=[0.5, 0.0, 1.0])
        g = GraspIntegrator(p, ref.start, duration=2.0, hand=hand,
                            coupling_gain="default" if coupled else None)
        g.set_hand_object_distance(distance)
        return g.run()

    free, coupled = run(False), run(True)
    err = lambda tr: np.linalg.norm(tr.fingertips - p.contacts, axis=2)[:, p.fingers_involved].mean(axis=1)  # noqa: E731
    far = np.linalg.norm(coupled.hand_position - [0.5, 0.0, 1.0], axis=1) > 0.05
    assert np.all(err(coupled)[far][1:] >= err(free)[far][1:] - 1e-9)
    assert err(coupled)[far][-1] > err(free)[far][-1] + 0.003
    assert err(coupled)[-1] < 0.002  # the force vanished: the grasp still closes
    # a hand held 5 cm away (servoing not done) keeps the fingers about 5 cm from the contacts
    held = run(True, distance=0.05)
    assert np.all(err(held)[-1] > 0.03)


def test_uninvolved_fingers_stay_within_their_stabilisation_limits():
    for type_id in ("tripod", "pinch", "thumb_3_finger"):
        for scale in (0.5, 1.0, 1.5):
            p, ref = _setup(type_id, scale)
            tr = integrate_grasp(p, ref.start, duration=2.0)
            d = np.linalg.norm(tr.fingertips, axis=2)[:, ~p.fingers_involved]
            # the limits are springs, so allow a millimetre or two of give
            assert np.all(d >= p.stabilisation_min[~p.fingers_involved] - 0.002)
            assert np.all(d <= p.stabilisation_max[~p.fingers_involved] + 0.002)


def test_limit_springs_hold_a_finger_inside_a_tight_reach():
    p, ref = _setup("pinch")
    reach = np.linalg.norm(p.contacts, axis=1)
    tight = p.replace(stabilisation_max=np.where(p.fingers_involved, p.stabilisation_max, reach + 0.004),
                      limit_stiffness=2000.0)
    free = integrate_grasp(p, ref.start, duration=2.0)
    held = integrate_grasp(tight, ref.start, duration=2.0)
    # the start posture lies outside the tight reach; after 0.2 s the limit holds
    over = lambda tr: (np.linalg.norm(tr.fingertips, axis=2) - tight.stabilisation_max)[20:, 2:].max()  # noqa: E731
    assert over(free) > 0.005 and over(held) < 0.001


def test_integrator_rejects_bad_input():
    p, ref = _setup()
    with pytest.raises(ValueError):
        GraspIntegrator(p, ref.start[:4], duration=2.0)
    with pytest.raises(ValueError):
        GraspIntegrator(p, ref.start, duration=-1.0)
    g = GraspIntegrator(p, ref.start, duration=2.0)
    with pytest.raises(ValueError):
        g.step(np.full((5, 3), np.nan))
    with pytest.raises(ValueError):
        g.set_hand_goal([0.1, 0.2, 0.3])  # no hand DMP
    with pytest.raises(ValueError):
        g.set_hand_object_distance(-1.0)
