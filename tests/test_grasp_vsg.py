"""VSG model (thesis Ch 4.3): spring groups, parameter object, serialisation, validation."""

import json

import numpy as np
import pytest

from grasp import taxonomy as tx
from grasp import vsg


def _params(**changes):
    return tx.reference_parameters("tripod").replace(**changes)


def test_contact_spring_alone_is_critically_damped_without_overshoot():
    # One fingertip, contact spring with constant stiffness, starting 50 mm from its contact.
    k = 40.0
    contact = np.zeros((5, 3))
    x = np.zeros((5, 3))
    x[:, 0] = 0.05
    v = np.zeros((5, 3))
    dt, distances = 1e-3, []
    for _ in range(4000):
        a = vsg.contact_spring_forces(x, v, contact, np.full(5, k))
        v = v + dt * a
        x = x + dt * v
        distances.append(x[0, 0])
    distances = np.array(distances)
    assert distances.min() > -1e-6  # never crosses the contact: no overshoot
    assert abs(distances[-1]) < 1e-4  # and converges
    # the analytic critically damped solution x0 (1 + w t) exp(-w t)
    t = dt * np.arange(1, 4001)
    w = np.sqrt(k)
    assert np.allclose(distances, 0.05 * (1 + w * t) * np.exp(-w * t), atol=5e-4)


def test_underdamped_would_overshoot_so_the_test_above_can_fail():
    k, zeta = 40.0, 2.0  # r = zeta / (2 sqrt k) << 1
    x, v, dt, xs = 0.05, 0.0, 1e-3, []
    for _ in range(4000):
        v += dt * (-k * x - zeta * v)
        x += dt * v
        xs.append(x)
    assert min(xs) < -0.01


def test_finger_spring_lengths_equal_eq_4_18_distances():
    p = tx.reference_parameters("spherical_power")
    final = tx.reference_grasp("spherical_power").final_configuration
    for m, (i, j) in enumerate(vsg.FINGER_SPRING_PAIRS):
        assert p.finger_lengths[m] == pytest.approx(np.linalg.norm(final[i] - final[j]))
    assert np.allclose(p.stabilisation_lengths, np.linalg.norm(final, axis=1))


def test_final_configuration_is_an_equilibrium_of_the_enclose_stage():
    p = tx.reference_parameters("prismatic_wrap")
    a = vsg.vsg_acceleration(p.contacts, np.zeros((5, 3)), p.t_end, p)
    assert np.abs(a).max() < 1e-9


def test_connectivity_matches_eq_4_16():
    K = vsg.finger_spring_matrix(np.arange(1, 12, dtype=float))
    assert np.allclose(K, K.T)
    # ring-index, pinkie-index, pinkie-middle are not connected
    assert K[1, 3] == K[1, 4] == K[2, 4] == 0
    assert K[0, 1] == 1 and K[0, 4] == 4 and K[1, 2] == 5 and K[2, 3] == 6 and K[3, 4] == 7


def test_spring_terms_reassemble_the_forces():
    rng = np.random.default_rng(0)
    x = rng.normal(0.0, 0.05, (7, 5, 3))  # a batch of 7 frames
    v = rng.normal(0.0, 0.1, (7, 5, 3))
    p = _params()
    kf = p.finger_constants
    el, dp = vsg.finger_spring_terms(x, v, p.finger_lengths)
    direct = vsg.finger_spring_forces(x, v, kf, p.finger_lengths)
    rebuilt = np.einsum("m,tmic->tic", kf, el) - np.einsum("m,tmic->tic", 2 * np.sqrt(kf), dp)
    assert np.allclose(direct, rebuilt)
    kc = p.contact_constants
    el, dp = vsg.contact_spring_terms(x, v, p.preshape_anchors)
    assert np.allclose(
        vsg.contact_spring_forces(x, v, p.preshape_anchors, kc),
        kc[:, None] * el - 2 * np.sqrt(kc)[:, None] * dp,
    )
    ks = p.stabilisation_constants
    el, dp = vsg.stabilisation_spring_terms(x, v, p.stabilisation_lengths)
    assert np.allclose(
        vsg.stabilisation_spring_forces(x, v, ks, p.stabilisation_lengths, np.zeros(5), np.full(5, 9.0), 0.0),
        ks[:, None] * el - 2 * np.sqrt(ks)[:, None] * dp,
    )
    # finger springs are internal forces: they sum to zero over the fingertips
    assert np.allclose(direct.sum(axis=-2), 0.0)


def test_stabilisation_limits_push_back_inside():
    p = _params()
    x = np.zeros((5, 3))
    x[:, 2] = p.stabilisation_max + 0.01  # every fingertip beyond its maximum reach
    v = np.zeros((5, 3))
    v[:, 2] = 0.1  # moving outwards: the limit adds a second radial damper
    f = vsg.stabilisation_spring_forces(
        x, v, np.ones(5), x[:, 2], p.stabilisation_min, p.stabilisation_max, p.limit_stiffness,
    )
    assert np.allclose(f[:, 2], -p.limit_stiffness * 0.01 - 2 * 2.0 * 0.1)
    assert np.allclose(f[:, :2], 0.0)
    x[:, 2] = (p.stabilisation_min + p.stabilisation_max) / 2
    f = vsg.stabilisation_spring_forces(
        x, np.zeros((5, 3)), np.zeros(5), x[:, 2], p.stabilisation_min,
        p.stabilisation_max, p.limit_stiffness,
    )
    assert np.allclose(f, 0.0)


def test_two_stage_stiffness_rises_in_each_stage_and_saturates():
    p = _params()
    ts = np.linspace(0, p.t_end, 301)
    k = np.array([p.contact_stiffness(t)[0] for t in ts])
    pre, enc = ts < p.t_pre, ts >= p.t_pre
    assert k[0] == 0 and np.all(np.diff(k[pre]) >= 0) and np.all(np.diff(k[enc]) >= 0)
    # the reference preshape ramp reaches 99 % at T_pre, the enclose ramp saturates
    assert k[pre][-1] == pytest.approx(p.contact_constants[0], rel=0.011)
    assert k[-1] == pytest.approx(p.contact_constants[0], rel=1e-3)
    assert np.allclose(p.contact_stiffness(ts), k[:, None] * p.contact_constants / p.contact_constants[0])
    assert p.contact_anchors(ts).shape == (301, 5, 3)
    assert np.allclose(p.contact_anchors(0.0), p.preshape_anchors)
    assert np.allclose(p.contact_anchors(p.t_pre), p.contacts)


def test_preshape_anchors_lie_outside_the_contacts_away_from_the_object():
    p = tx.reference_parameters("tripod")
    inv = p.fingers_involved
    out = np.linalg.norm(p.preshape_anchors - p.object_centre, axis=1)
    inside = np.linalg.norm(p.contacts - p.object_centre, axis=1)
    assert np.allclose(out[inv] - inside[inv], p.preshape_lengths[inv])
    assert np.allclose(np.linalg.norm(p.preshape_anchors - p.contacts, axis=1), p.preshape_lengths)


def test_per_finger_preshape_directions_place_each_preshape_point():
    p = tx.reference_parameters("tripod")
    n = np.array([[2.0, 0, 0], [0, 0, 0.5], [0, -1, 0], [0, 0, 0], [1, 1, 0]])
    q = p.replace(preshape_directions=n)
    unit = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0], [0, 0, 0], [2 ** -0.5, 2 ** -0.5, 0]])
    assert np.allclose(q.preshape_directions, unit)
    assert np.allclose(q.preshape_anchors, p.contacts + p.preshape_lengths[:, None] * unit)
    assert np.allclose(q.contact_anchors(q.t_pre / 2), q.preshape_anchors)
    assert np.allclose(q.contact_anchors(q.t_pre), q.contacts)
    assert vsg.VSGParameters.from_json(q.to_json()) == q
    assert np.allclose(p.replace(preshape_directions=None).preshape_anchors, p.preshape_anchors)
    with pytest.raises(ValueError, match="preshape_directions"):
        p.replace(preshape_directions=np.ones((4, 3)))


def test_preshape_ramp_rate_defaults_to_the_enclose_rate():
    p = _params(preshape_ramp_rate=None, ramp_rate=3.0)
    assert p.preshape_ramp_rate == 3.0
    q = _params(preshape_ramp_rate=1.0, ramp_rate=3.0)
    kc = q.contact_constants
    assert np.allclose(q.contact_stiffness(q.t_pre / 2), kc * vsg.stiffness_ramp(q.t_pre / 2, 1.0))
    assert np.allclose(q.contact_stiffness(q.t_pre + 0.5), kc * vsg.stiffness_ramp(0.5, 3.0))


def test_uninvolved_fingers_have_zero_contact_stiffness():
    p = tx.reference_parameters("pinch")
    assert np.all(p.contact_constants[2:] == 0)
    assert np.all(p.contact_constants[:2] > 0)


def test_serialisation_round_trip_through_plain_json():
    p = tx.reference_parameters("pinch")
    text = json.dumps(p.to_dict())
    q = vsg.VSGParameters.from_dict(json.loads(text))
    assert q == p
    assert vsg.VSGParameters.from_json(p.to_json()) == p
    assert q.fingers_involved.dtype == bool and q.grasp_type == "pinch"


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"stiffness": -np.ones(11)}, "non-negative"),
        ({"stiffness": np.full(11, np.nan)}, "NaN"),
        ({"stiffness": np.ones(10)}, "shape"),
        ({"contacts": np.zeros((4, 3))}, "shape"),
        ({"fingers_involved": [1, 1, 0]}, "fingers_involved"),
        ({"t_pre": 99.0}, "t_pre"),
        ({"t_end": float("nan")}, "t_end"),
        ({"stabilisation_min": np.full(5, 0.5)}, "stabilisation_min"),
        ({"grasp_type": "power_claw"}, "unknown grasp type"),
        ({"stiffness": ["a"] * 11}, "numeric"),
    ],
)
def test_invalid_parameters_raise_value_error(changes, message):
    with pytest.raises(ValueError, match=message):
        _params(**changes)


def test_from_dict_rejects_unknown_keys_and_bad_json():
    d = _params().to_dict()
    d["surprise"] = 1
    with pytest.raises(ValueError, match="unknown"):
        vsg.VSGParameters.from_dict(d)
    with pytest.raises(ValueError, match="JSON"):
        vsg.VSGParameters.from_json("{not json")


def test_vsg_acceleration_evaluates_all_frames_of_a_demonstration_at_once():
    p = tx.reference_parameters("spherical_precision")
    rng = np.random.default_rng(3)
    x = p.contacts + rng.normal(0, 0.01, (40, 5, 3))
    v = rng.normal(0, 0.05, (40, 5, 3))
    t = np.linspace(0.0, p.t_end, 40)
    batch = vsg.vsg_acceleration(x, v, t, p)
    single = np.array([vsg.vsg_acceleration(x[k], v[k], t[k], p) for k in range(40)])
    assert batch.shape == (40, 5, 3) and np.allclose(batch, single)
