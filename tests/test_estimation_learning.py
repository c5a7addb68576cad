"""RFWR, the DMP of the hand approach, and learn_primitive end to end (§6.5)."""

import json

import numpy as np
import pytest

from bench.demos import synthetic_demo
from grasp.demo import DemonstrationError
from grasp.learn import learn_primitive, reproduction_error_m
from grasp.rfwr import RFWR
from grasp.vsg import VSGParameters
from tests.estimation_fixtures import known_phase_demo


def test_rfwr_learns_a_nonlinear_function_incrementally():
    rng = np.random.default_rng(0)
    x = rng.uniform(0.0, 1.0, 300)
    y = np.sin(8 * x) * np.exp(-x) + 0.3 * x
    model = RFWR(1, 1).fit(x[:, None], (y + rng.normal(0, 0.01, x.shape))[:, None])
    grid = np.linspace(0.05, 0.95, 50)
    err = model.predict(grid[:, None])[:, 0] - (np.sin(8 * grid) * np.exp(-grid) + 0.3 * grid)
    assert np.sqrt(np.mean(err ** 2)) < 0.03
    assert 5 <= model.n_fields <= 40


def test_learn_primitive_from_mocap_demo_is_json_and_reproduces():
    sd = synthetic_demo("thumb_4_finger", 3, "mocap")
    lp = learn_primitive(sd.demo, grasp_type="thumb_4_finger")
    d = json.loads(json.dumps(lp.to_dict()))
    vsg = VSGParameters.from_dict(d["vsg"])
    assert np.all(vsg.stiffness >= 0) and vsg.grasp_type == "thumb_4_finger"
    assert 10 <= len(d["hand_dmp"]["weights"][0]) <= 20
    assert d["segmentation"]["t_start"] < d["segmentation"]["t_pre"] < d["segmentation"]["t_end"]
    assert d["diagnostics"]["estimation"]["n_subsets"] >= 2
    assert reproduction_error_m(lp) < 0.05
    rollout_t, rollout = lp.hand_dmp.rollout(0.01)
    assert np.linalg.norm(rollout[-1] - lp.hand_dmp.goal) < 0.01


def test_learn_primitive_rejects_a_demo_without_grasp():
    d = known_phase_demo()
    still = d.slice(0, 20)
    with pytest.raises(DemonstrationError):
        learn_primitive(still)


def test_preshape_points_are_the_demonstrated_fingertips_at_tpre():
    """Per-finger preshape directions (§4.3.5 equilibrium from the example): the preshape
    points of the involved fingers lie at the demonstrated fingertips at Tpre, the uninvolved
    ones at their contacts, and they survive JSON and follow the object scale like the radial
    preshape (Eq 7.9 about the object centre)."""
    from grasp.adapt import adapt_to_scale
    from grasp.learn import prepare_demonstration, with_demonstrated_preshape
    sd = synthetic_demo("tripod", 100, "mocap")
    prep = prepare_demonstration(sd.demo, grasp_type="tripod")
    seg = prep.segmentation
    preshape = prep.fingertips[seg.pre - seg.start]
    g = with_demonstrated_preshape(prep.geometry, preshape)
    fingers = g.fingers_involved
    assert np.allclose(g.preshape_anchors[fingers], preshape[fingers], atol=1e-9)
    assert np.allclose(g.preshape_anchors[~fingers], g.contacts[~fingers])
    assert np.allclose(np.linalg.norm(g.preshape_directions[fingers], axis=1), 1.0)
    back = VSGParameters.from_json(g.to_json())
    assert back == g and np.allclose(back.preshape_anchors, g.preshape_anchors)
    centre = g.object_centre
    scaled = adapt_to_scale(g, 0.8, centre)
    assert np.allclose(scaled.preshape_anchors[fingers], centre + 0.8 * (preshape[fingers] - centre))


def test_refinement_fits_the_reproduction_and_keeps_stiffness_bounded():
    from grasp.estimate import REFINEMENT_K_MAX
    sd = synthetic_demo("tripod", 100, "mocap")
    lp = learn_primitive(sd.demo, grasp_type="tripod")
    ref = lp.diagnostics["refinement"]
    assert ref["rms_after_m"] < 0.7 * ref["rms_before_m"]
    assert reproduction_error_m(lp) < 0.01
    assert np.all((lp.vsg.stiffness >= 0) & (lp.vsg.stiffness <= REFINEMENT_K_MAX))


def test_refinement_moves_displaced_preshape_points_back():
    """The refinement fits the preshape points (grasp.estimate.REFINEMENT_PRESHAPE_OFFSET_M):
    on the reproduction of a known tripod instance (Table 8.2 constants, 2 s), refined from its
    own constants on a geometry whose preshape points are displaced by 10 mm, without the prior
    (which trades sub-millimetre deviations for typical constants), the points return to
    within 1 mm of the true ones and the deviation falls below a tenth of the start's."""
    from grasp import taxonomy
    from grasp.estimate import refine_by_reproduction, reproduce, with_preshape_points
    truth = taxonomy.reference_parameters("tripod").replace(t_pre=1.32, t_end=2.0, preshape_ramp_rate=6.0)
    start = taxonomy.reference_grasp("tripod").start
    t = np.linspace(0.0, truth.t_end, 81)
    x = reproduce(truth, start, t)
    fingers = truth.fingers_involved
    shift = np.where(fingers[:, None], np.array([0.006, -0.008, 0.0]), 0.0)
    displaced = with_preshape_points(truth, truth.preshape_anchors + shift)
    ref = refine_by_reproduction(displaced, x, t, truth.stiffness, prior_weight=0.0)
    miss = np.linalg.norm(ref.vsg.preshape_anchors - truth.preshape_anchors, axis=1)[fingers]
    assert miss.max() < 0.001, miss
    assert ref.rms_after_m < 0.1 * ref.rms_before_m
    assert 0.007 < ref.preshape_offset_max_m < 0.013


def test_four_demonstrations_of_one_type_give_agreeing_constants():
    """Table 8.3 consistency under the refinement's log-normal prior
    (grasp.estimate.REFINEMENT_PRIOR_WEIGHT): four noisy mocap-like demonstrations of the
    thumb-3-finger grasp (other object sizes, hands and paces) give constants whose mean
    coefficient of variation is below 0.5 (0.83 with the earlier prior on sqrt k, whose weakly
    observed finger springs went to 0 in some demonstrations), and no constant collapses to 0."""
    from grasp.estimate import REFINEMENT_K_MIN, TYPICAL_K
    K = np.stack([learn_primitive(synthetic_demo("thumb_3_finger", 100 + j, "mocap").demo,
                                  grasp_type="thumb_3_finger").vsg.stiffness for j in range(4)])
    assert np.all(K >= REFINEMENT_K_MIN * np.asarray(TYPICAL_K) * (1.0 - 1e-9))
    cv = K.std(axis=0) / K.mean(axis=0)
    assert cv.mean() < 0.5, cv.round(2)


def test_fingertips_lost_through_the_end_of_the_grasp_are_not_observed_at_the_end():
    """``PreparedDemonstration.observed_at_end``: a fingertip with a tracking gap around Tend is
    filled (carried along with the hand) but not seen at Tend."""
    from dataclasses import replace

    from grasp.learn import END_OBSERVATION_WINDOW_S, prepare_demonstration
    sd = synthetic_demo("tripod", 7, "stereo")
    full = prepare_demonstration(sd.demo, grasp_type="tripod")
    assert full.observed_at_end.all()
    seg = full.segmentation
    tips = sd.demo.fingertips.copy()
    gap = np.abs(sd.demo.t - seg.t_end) < END_OBSERVATION_WINDOW_S + 0.02
    tips[gap, 0] = np.nan
    lost_thumb = prepare_demonstration(replace(sd.demo, fingertips=tips), grasp_type="tripod")
    assert lost_thumb.observed_at_end.tolist() == [False, True, True, True, True]
    closing = (sd.demo.t >= lost_thumb.segmentation.t_pre) & (sd.demo.t <= lost_thumb.segmentation.t_end)
    assert lost_thumb.closing_tracked[0] == pytest.approx(1 - (gap & closing).sum() / closing.sum())
    assert lost_thumb.closing_tracked[0] < 1.0
    assert np.all(lost_thumb.closing_tracked[1:] == 1.0) and np.all(full.closing_tracked == 1.0)


def test_stereo_in_hand_fingertips_lie_near_the_noise_free_ones():
    """The second smoothing pass at stereo rates (grasp.learn.IN_HAND_WINDOW_STEREO_S): the
    in-hand fingertips of a 4 mm stereo-like sample lie within 6 mm (mean) of those of the
    same sample without noise (about 6.9 mm without the pass)."""
    from grasp import synth
    from grasp.demo import Demonstration
    from grasp.learn import prepare_demonstration
    errors = []
    for tid in ("tripod", "spherical_power", "pinch"):
        sd = synthetic_demo(tid, 300, "stereo")
        clean = synth.sample_stereo(sd.motion, 25.0, 0.0, seed=300)
        d0 = Demonstration(t=clean.t, hand_position=clean.hand_position, fingertips=clean.fingertips,
                           source="stereo", hand_length_m=sd.motion.hand_length,
                           object_position=sd.demo.object_position)
        p, p0 = prepare_demonstration(sd.demo, grasp_type=tid), prepare_demonstration(d0, grasp_type=tid)
        a = max(p.segmentation.start, p0.segmentation.start)
        b = min(p.segmentation.end, p0.segmentation.end)
        G = p.fingertips[a - p.segmentation.start:b - p.segmentation.start + 1]
        G0 = p0.fingertips[a - p0.segmentation.start:b - p0.segmentation.start + 1]
        errors.append(np.linalg.norm(G - G0, axis=2).mean())
    assert np.mean(errors) < 0.006, errors


def test_hand_length_is_estimated_from_the_relaxed_hand():
    """§7.3.2 without a measured hand: the relaxed hand before the reach gives the length."""
    from grasp.humanhand import HumanHand
    from grasp.learn import demonstrated_hand_length
    from grasp.normalize import estimate_hand_length

    rng = np.random.default_rng(0)
    for scale in (0.85, 1.0, 1.15):
        hand = HumanHand(scale)
        relaxed = hand.fingertips(hand.rest_posture()) + rng.normal(0.0, 0.004, (25, 5, 3))
        # fingertip distances only (the markerless palm is biased): 4 mm of noise leaves ~2 %
        assert estimate_hand_length(relaxed) == pytest.approx(hand.length, rel=0.03)
    with pytest.raises(DemonstrationError):
        estimate_hand_length(np.full((5, 5, 3), 0.01))  # millimetre-sized: not a hand
    for grasp_type, seed, scale in (("tripod", 3, 0.87), ("prismatic_wrap", 4, 1.13)):
        sample = synthetic_demo(grasp_type, seed, "stereo", hand_scale=scale)
        assert demonstrated_hand_length(sample.demo) == pytest.approx(sample.motion.hand_length, rel=0.04)


def test_secant_jacobian_takes_differences_then_meets_the_secant_condition():
    """grasp.estimate._SecantJacobian: forward differences at the start (inwards at an upper
    bound), exact rows where given, and between refreshes Broyden's update, after which the
    Jacobian maps the last step to the last change of the residual."""
    from grasp.estimate import _SecantJacobian

    def residual(z):
        return np.array([z[0] ** 2 + z[1], np.sin(z[1]), z[0] * z[1]])

    def exact_rows(z):
        return np.array([2]), np.array([[z[1], z[0]]])

    jac = _SecantJacobian(residual, upper=np.array([1.0, 10.0]), rel_step=1e-6, refresh=3,
                          exact_rows=exact_rows)
    z0 = np.array([1.0, 0.5])
    jac.fun(z0)
    J0 = jac(z0)
    assert np.allclose(J0, [[2.0, 1.0], [0.0, np.cos(0.5)], [0.5, 1.0]], atol=1e-5)
    z1 = np.array([0.8, 0.9])
    r1 = jac.fun(z1)
    J1 = jac(z1)
    assert np.allclose(J1[:2] @ (z1 - z0), (r1 - residual(z0))[:2])
    assert np.allclose(J1[2], [0.9, 0.8])
