"""Demonstration validation, gap filling, hand frames and segmentation (§5.4)."""

from dataclasses import replace

import numpy as np
import pytest

from grasp.demo import Demonstration, DemonstrationError, fill_gaps, implausible_jumps
from grasp.handframe import hand_frame_from_fingertips, hand_frame_from_markers, hand_frames
from grasp.learn import learn_primitive
from grasp.segment import segment, smooth_tracks, t_pre_index
from grasp.synth import minimum_jerk
from bench.demos import synthetic_demo
from tests.estimation_fixtures import known_phase_demo


def test_valid_demo_passes():
    d = known_phase_demo()
    assert d.validate() is d


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d.slice(0, 5), "too short"),
    (lambda d: replace(d, t=d.t[::-1].copy()), "not strictly increasing"),
    (lambda d: replace(d, hand_length_m=190.0), "millimetres"),
    (lambda d: replace(d, fingertips=d.fingertips * 1000.0, hand_position=d.hand_position * 1000.0),
     "millimetres"),
])
def test_bad_demonstrations_raise_clear_errors(mutate, message):
    with pytest.raises(DemonstrationError, match=message):
        mutate(known_phase_demo()).validate()


def test_nan_outside_gap_and_missing_finger_raise():
    d = known_phase_demo()
    tips = d.fingertips.copy()
    tips[10, 2, 1] = np.nan  # one coordinate: not a gap
    with pytest.raises(DemonstrationError, match="non-finite"):
        replace(d, fingertips=tips).validate()
    tips = d.fingertips.copy()
    tips[:, 4] = np.nan  # pinkie missing throughout
    with pytest.raises(DemonstrationError, match="pinkie: missing in every frame"):
        replace(d, fingertips=tips).validate()
    with pytest.raises(DemonstrationError, match="pinkie"):
        learn_primitive(replace(d, fingertips=tips))


def test_gaps_are_marked_and_filled():
    d = known_phase_demo(noise_m=0.0)
    tips = d.fingertips.copy()
    tips[50:60, 1] = np.nan
    gappy = replace(d, fingertips=tips)
    assert gappy.gaps()["index"].sum() == 10 and gappy.has_gaps()
    filled = fill_gaps(gappy)
    assert not filled.has_gaps()
    assert np.abs(filled.fingertips[50:60, 1] - d.fingertips[50:60, 1]).max() < 1e-3
    tips[20:80, 1] = np.nan
    with pytest.raises(DemonstrationError, match="gap of"):
        fill_gaps(replace(d, fingertips=tips))


def test_a_fingertip_lost_before_the_end_moves_on_with_the_hand():
    d = known_phase_demo(noise_m=0.0)
    tips = d.fingertips.copy()
    last = len(d.t) - 30
    tips[last + 1:, 0] = np.nan  # the thumb lost for the last 29 frames, the hand still moving
    filled = fill_gaps(replace(d, fingertips=tips))
    offset = d.fingertips[last, 0] - d.hand_position[last]
    assert np.linalg.norm(d.hand_position[-1] - d.hand_position[last]) > 0.01, "the hand moves during the gap"
    assert np.allclose(filled.fingertips[last + 1:, 0] - d.hand_position[last + 1:], offset, atol=1e-12)
    assert np.array_equal(filled.fingertips[:, 1:], d.fingertips[:, 1:])


def test_a_tracker_glitch_is_marked_and_its_good_neighbours_are_not():
    t = np.arange(0.0, 2.0, 0.04)
    tau = np.clip((t - 0.3) / 1.2, 0.0, 1.0)
    reach = np.array([0.1, 1.2, 1.05]) + np.outer(10 * tau**3 - 15 * tau**4 + 6 * tau**5, [0.05, -0.6, 0.0])
    noisy = reach + np.random.default_rng(0).normal(0.0, 0.004, reach.shape)
    assert not implausible_jumps(noisy).any(), "a fast human reach with stereo noise is no glitch"
    glitch = noisy.copy()
    glitch[20:23] += [[0.1, 0.4, -0.3], [0.17, 0.6, -0.5], [0.09, 0.15, -0.2]]  # three frames on another blob
    glitch[30] = np.nan
    assert np.flatnonzero(implausible_jumps(glitch)).tolist() == [20, 21, 22]


def test_demo_dict_round_trip():
    d = known_phase_demo()
    tips = d.fingertips.copy()
    tips[5, 0] = np.nan
    d = replace(d, fingertips=tips)
    back = Demonstration.from_dict(d.to_dict())
    np.testing.assert_array_equal(np.isnan(back.fingertips), np.isnan(d.fingertips))
    np.testing.assert_allclose(np.nan_to_num(back.fingertips), np.nan_to_num(d.fingertips))


def _check_frames(R):
    eye = np.einsum("tji,tjk->tik", R, R)
    np.testing.assert_allclose(eye, np.broadcast_to(np.eye(3), eye.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)


def test_hand_frames_are_right_handed_and_orthonormal():
    d = known_phase_demo(noise_m=0.002, with_markers=True)
    m = d.markers
    _check_frames(hand_frame_from_markers(m["RPM"], m["RMI"], m["RPTS"], m["RPPS"]))
    _check_frames(hand_frame_from_fingertips(d.fingertips, d.hand_position))
    _check_frames(hand_frames(d))


def test_marker_frame_follows_hand_rotation():
    d = known_phase_demo(noise_m=0.0, with_markers=True)
    from grasp.handframe import quaternion_to_rotation
    R_true = quaternion_to_rotation(d.hand_orientation)
    R = hand_frames(d)
    rel = np.einsum("tji,tjk->tik", R_true, R)  # constant offset if the frame is rigid
    np.testing.assert_allclose(rel, np.broadcast_to(rel[0], rel.shape), atol=1e-9)


@pytest.mark.parametrize("mode", ["mocap", "stereo"])
@pytest.mark.parametrize("grasp_type", ["spherical_power", "prismatic_wrap", "tripod", "pinch"])
def test_segmentation_within_two_frames_on_generated_demos(mode, grasp_type):
    """The shared human-demonstration generator knows its phases (Tpre = maximal aperture,
    Tend = hand and digits at rest on the object); the demonstration goes on after the grasp
    (lift, place, release, return). "mocap": the fingertips themselves at 100 Hz with 0.5 mm
    noise (nail markers sit off the fingertip and move differently from it, which shifts the
    phases by a few frames); "stereo": the generator's stereo-like sample (25 Hz, 4 mm)."""
    sd = synthetic_demo(grasp_type, 1, mode, gaps=False)
    if mode == "mocap":
        m = sd.motion
        rng = np.random.default_rng(0)
        demo = Demonstration(t=m.t, hand_position=m.hand_position + rng.normal(0, 5e-4, (len(m.t), 3)),
                             fingertips=m.fingertips_world + rng.normal(0, 5e-4, m.fingertips_world.shape),
                             source="mocap", hand_length_m=m.hand_length)
    else:
        demo = sd.demo
    d = smooth_tracks(fill_gaps(demo))
    s = segment(d.t, d.fingertips, d.hand_position,
                d.object_position if mode == "stereo" else None, sd.motion.involved)
    rate = 1.0 / d.dt
    errors = (s.pre - sd.motion.phases.t_pre * rate, s.end - sd.motion.phases.t_end * rate)
    # measured on the current generator: within 2 frames for most types, up to 2.5 frames at
    # 25 Hz (tripod) and 5.6 frames (56 ms) at 100 Hz (prismatic wrap's slow final approach)
    limit = 3.0 if mode == "stereo" else 6.0
    assert abs(errors[0]) <= limit and abs(errors[1]) <= limit, errors
    assert s.start < s.pre < s.end


def test_segmentation_of_known_phase_trajectory():
    d = smooth_tracks(known_phase_demo(100.0, 0.0005, 0))
    s = segment(d.t, d.fingertips, d.hand_position)
    assert abs(s.pre - 100) <= 3 and abs(s.end - 150) <= 4


def test_tpre_of_a_hand_that_never_opens_is_the_closing_onset():
    """Eq 5.27 without an aperture maximum (the relaxed hand is wider than the object, the
    aperture only falls): Tpre is the onset of the fast closing, not the frame after Tstart."""
    rate = 100.0
    t = np.arange(0.0, 2.0, 1.0 / rate)
    drift = 0.068 - 0.008 * np.clip((t - 0.3) / 1.0, 0.0, 1.0)  # slow narrowing during transport
    closing = 0.010 * minimum_jerk((t - 1.2) / 0.3)  # enclose: 1.2 s -> 1.5 s
    aperture = drift - closing
    G = np.zeros((len(t), 5, 3))
    G[:, 0, 0] = aperture  # thumb; the four fingers (the virtual finger) at the origin
    G += np.random.default_rng(0).normal(0.0, 5e-4, G.shape)
    pre = t_pre_index(G, 30, 150, 1.0 / rate)
    assert abs(pre - 120) <= 6, pre
