"""Position and quaternion DMPs (thesis §4.4.1): fitting, goal/start/duration changes, quaternions."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from grasp.dmp import DMP, QuaternionDMP, basis_features, default_basis, quat_error, quat_log, quat_exp


def _demo(duration=1.5, n=151):
    t = np.linspace(0.0, duration, n)
    p = t / duration
    mj = 10 * p**3 - 15 * p**4 + 6 * p**5
    start, goal = np.array([0.3, -0.2, 0.9]), np.array([0.55, 0.1, 1.05])
    y = start + (goal - start) * mj[:, None]
    y[:, 2] += 0.08 * np.sin(np.pi * mj)
    return t, y


def test_lwr_fit_reproduces_the_demonstration():
    t, y = _demo()
    dmp = DMP(3, 20).fit(t, y)
    _, out = dmp.rollout(t[1] - t[0])
    rmse = np.sqrt(np.mean(np.sum((out - y) ** 2, axis=1)))
    assert rmse < 0.002
    assert np.allclose(dmp.start, y[0]) and np.allclose(dmp.goal, y[-1])
    assert dmp.duration == pytest.approx(1.5)


def test_forcing_term_is_eq_4_29_and_weights_can_be_set_from_outside():
    dmp = DMP(2, 6)
    assert np.allclose(dmp.forcing(0.5), 0.0)
    w = np.arange(12, dtype=float).reshape(2, 6)
    dmp.weights = w
    s = 0.37
    psi = np.exp(-dmp.widths * (s - dmp.centres) ** 2)
    assert np.allclose(dmp.forcing(s), w @ psi * s / psi.sum())
    assert np.allclose(basis_features(s, dmp.centres, dmp.widths) @ w.T, dmp.forcing(s))
    other = DMP(2, 6, weights=w, centres=dmp.centres, widths=dmp.widths)
    assert np.allclose(other.forcing(s), dmp.forcing(s))


def test_new_goal_and_start_are_reached():
    t, y = _demo()
    dmp = DMP(3, 10).fit(t, y)
    dmp.set_goal([0.4, 0.3, 1.2])
    dmp.set_start([0.2, 0.0, 0.8])
    _, out = dmp.rollout(0.01, duration=3.0)
    assert np.allclose(out[0], [0.2, 0.0, 0.8])
    assert np.linalg.norm(out[-1] - [0.4, 0.3, 1.2]) < 1e-3


def test_temporal_scaling_traces_the_same_path_slower():
    t, y = _demo()
    dmp = DMP(3, 10).fit(t, y)
    _, fast = dmp.rollout(0.005)
    dmp.duration = 3.0
    _, slow = dmp.rollout(0.01)
    assert np.allclose(fast, slow, atol=1e-6)


def test_retarget_moves_the_learned_path_by_the_similarity_of_start_and_goal():
    t, y = _demo()
    dmp = DMP(3, 20).fit(t, y)
    _, learned = dmp.rollout(0.01)
    axis = np.cross(y[-1] - y[0], [0.0, 0.0, 1.0])  # a turn about an axis normal to the movement
    turn = Rotation.from_rotvec(1.3 * axis / np.linalg.norm(axis)).as_matrix()
    scale, start = 0.25, np.array([0.1, 0.6, 1.0])
    goal = start + scale * turn @ (y[-1] - y[0])
    dmp.retarget(start, goal)
    _, moved = dmp.rollout(0.01)
    expected = start + scale * (learned - y[0]) @ turn.T
    assert np.abs(moved - expected).max() < 1e-9
    # without retargeting the learned excursion stays at full size in base axes
    plain = DMP(3, 20).fit(t, y)
    plain.set_start(start)
    plain.set_goal(goal)
    _, unscaled = plain.rollout(0.01)
    assert np.abs(unscaled - expected).max() > 0.02


def test_retarget_onto_a_standstill_is_the_point_attractor_and_a_learned_standstill_keeps_its_forcing():
    t, y = _demo()
    dmp = DMP(3, 10).fit(t, y)
    dmp.retarget([0.2, 0.4, 1.0], [0.2, 0.4, 1.0])
    assert np.all(dmp.weights == 0.0)
    w = np.ones((3, 10))
    still = DMP(3, 10, weights=w, start=[0.1, 0.1, 0.1], goal=[0.1, 0.1, 0.1])
    still.retarget([0.0, 0.0, 0.0], [0.1, 0.0, 0.0])
    assert np.array_equal(still.weights, w) and np.allclose(still.goal, [0.1, 0.0, 0.0])
    with pytest.raises(ValueError, match="3-D"):
        DMP(2, 5, goal=[0.1, 0.0]).retarget([0.0, 0.0], [0.0, 0.2])


def test_quaternion_retarget_shrinks_the_learned_excursion_with_the_rotation():
    t = np.linspace(0.0, 1.0, 101)
    mj = 10 * t**3 - 15 * t**4 + 6 * t**5
    rv = np.stack([0.6 * np.sin(np.pi * mj), 0.0 * mj, 1.2 * mj], axis=1)
    dmp = QuaternionDMP(20).fit(t, np.array([_quat(v) for v in rv]))
    start, goal = _quat([0.0, 0.0, 0.5]), _quat([0.0, 0.0, 0.6])
    dmp.retarget(start, goal)
    _, q = dmp.rollout(0.01)
    off_axis = np.abs(quat_error(q, np.repeat(start[None], len(q), axis=0))[:, :2]).max()
    assert off_axis < 0.6 * 0.1 / 1.2 * 1.5  # the 0.6 rad swing scaled by 0.1 / 1.2, to first order
    assert np.linalg.norm(quat_error(goal, q[-1])) < np.radians(1.0)


def test_dmp_rejects_bad_input():
    with pytest.raises(ValueError):
        DMP(0)
    with pytest.raises(ValueError):
        DMP(3, 1)
    with pytest.raises(ValueError, match="goal"):
        DMP(3).set_goal([np.nan, 0, 0])
    with pytest.raises(ValueError, match="shape"):
        DMP(3, 5, weights=np.zeros((3, 4)))
    with pytest.raises(ValueError, match="increase"):
        DMP(1).fit([0.0, 1.0, 0.5], np.zeros((3, 1)))
    with pytest.raises(ValueError, match="duration"):
        DMP(1).duration = -1.0
    with pytest.raises(ValueError):
        default_basis(1)


def _quat(rotvec):
    x, y, z, w = Rotation.from_rotvec(rotvec).as_quat()
    return np.array([w, x, y, z])


def test_quaternion_log_exp_round_trip_and_error_is_the_shortest_rotation():
    for v in ([0.1, -0.2, 0.3], [0.0, 0.0, 3.0], [1e-9, 0.0, 0.0]):
        q = _quat(np.array(v))
        assert np.allclose(quat_exp(quat_log(q)), q * np.sign(q[0]))
    a, b = _quat([0, 0, np.radians(170)]), _quat([0, 0, np.radians(-170)])
    assert np.allclose(quat_error(b, a), [0, 0, np.radians(20)], atol=1e-9)


@pytest.mark.parametrize("yaw_start, yaw_goal", [(170, -170), (-179, 179), (10, 160)])
def test_quaternion_dmp_keeps_unit_norm_and_reaches_goals_across_180_degrees(yaw_start, yaw_goal):
    t = np.linspace(0.0, 1.0, 101)
    yaw = np.radians(yaw_start) + np.radians(20.0) * (10 * t**3 - 15 * t**4 + 6 * t**5)
    demo = np.array([_quat([0.1 * np.sin(3 * ti), 0.0, a]) for ti, a in zip(t, yaw)])
    dmp = QuaternionDMP(10).fit(t, demo)
    goal = _quat([0.0, 0.0, np.radians(yaw_goal)])
    dmp.set_goal(goal)
    dmp.set_start(_quat([0.0, 0.0, np.radians(yaw_start)]))
    _, q = dmp.rollout(0.01, duration=2.5)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    assert np.linalg.norm(quat_error(goal, q[-1])) < np.radians(0.5)
    # no unwinding the long way round: the angle to the goal never exceeds the start's by much
    angles = np.linalg.norm(quat_error(goal, q), axis=1)
    assert angles.max() < angles[0] + np.radians(25)


def test_quaternion_dmp_reproduces_its_demonstration():
    t = np.linspace(0.0, 1.0, 101)
    mj = 10 * t**3 - 15 * t**4 + 6 * t**5  # at rest at both ends, as the fit assumes
    rv = np.stack([0.5 * np.sin(np.pi * mj), 0.8 * mj, -0.3 * mj], axis=1)
    demo = np.array([_quat(v) for v in rv])
    dmp = QuaternionDMP(20).fit(t, demo)
    _, q = dmp.rollout(0.01)
    err = np.linalg.norm(quat_error(demo, q), axis=1)
    assert err.max() < np.radians(2.0)


def test_dmps_round_trip_through_plain_json():
    import json

    t, y = _demo()
    dmp = DMP(3, 10).fit(t, y)
    back = DMP.from_dict(json.loads(json.dumps(dmp.to_dict())))
    assert np.allclose(back.rollout(0.01)[1], dmp.rollout(0.01)[1])
    q = QuaternionDMP(8, goal=[0.0, 0.0, 1.0, 0.0])
    q.weights[:] = 0.3
    q2 = QuaternionDMP.from_dict(json.loads(json.dumps(q.to_dict())))
    assert np.allclose(q2.weights, q.weights) and np.allclose(q2.goal, q.goal)
    with pytest.raises(ValueError, match="not a quaternion"):
        QuaternionDMP.from_dict(dmp.to_dict())
    bad = dmp.to_dict()
    del bad["goal"]
    with pytest.raises(ValueError, match="missing"):
        DMP.from_dict(bad)


def _wiping(duration=4.0, period=1.0, dt=0.01):
    """A reach from rest into a circular wiping pattern around (0.5, 0.2)."""
    t = np.arange(0.0, duration + 1e-9, dt)
    blend = np.clip(t / period, 0.0, 1.0)
    blend = 10 * blend**3 - 15 * blend**4 + 6 * blend**5
    centre = np.array([0.5, 0.2])
    circle = 0.05 * np.stack([np.cos(2 * np.pi * t / period) - 1.0, np.sin(2 * np.pi * t / period)], axis=1)
    start = np.array([0.3, 0.0])
    return t, start + (centre - start) * blend[:, None] + blend[:, None] * circle


def test_rhythmic_dmp_learns_the_transient_and_the_limit_cycle():
    from grasp.dmp import RhythmicDMP

    t, y = _wiping()
    dmp = RhythmicDMP(2, period=1.0).fit(t, y)
    _, out = dmp.rollout(y[0], 0.01, duration=8.0)
    n = len(t)
    assert np.sqrt(np.mean(np.sum((out[:n] - y) ** 2, axis=1))) < 0.002
    # after the demonstration it keeps repeating the cycle
    late = out[-201:]
    assert np.allclose(late[:101], late[100:], atol=0.002)
    assert np.ptp(late[:, 0]) > 0.08  # still oscillating with the 100 mm wide circle
    # a new anchor moves the pattern
    dmp.anchor = dmp.anchor + [0.1, 0.0]
    _, moved = dmp.rollout(y[0], 0.01, duration=8.0)
    assert np.allclose(moved[-101:].mean(axis=0), late[-101:].mean(axis=0) + [0.1, 0.0], atol=0.003)


def test_rhythmic_dmp_rejects_bad_input():
    from grasp.dmp import RhythmicDMP

    with pytest.raises(ValueError):
        RhythmicDMP(2, period=0.0)
    with pytest.raises(ValueError):
        RhythmicDMP(2, period=1.0, r0=2.0)
    t, y = _wiping(duration=0.5)
    with pytest.raises(ValueError, match="period"):
        RhythmicDMP(2, period=1.0).fit(t, y)
