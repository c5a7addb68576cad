"""Demonstration validation, gap filling, hand frames and segmentation (§5.4)."""

from dataclasses import replace

import numpy as np
import pytest

from grasp.demo import Demonstration, DemonstrationError, fill_gaps
from grasp.handframe import hand_frame_from_fingertips, hand_frame_from_markers, hand_frames
from grasp.learn import learn_primitive
from grasp.segment import segment, smooth_tracks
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
    (lift, place, release, return)."""
    sd = synthetic_demo(grasp_type, 1, mode, gaps=False)
    d = smooth_tracks(fill_gaps(sd.demo))
    s = segment(d.t, d.fingertips, d.hand_position,
                d.object_position if mode == "stereo" else None, sd.motion.involved)
    rate = 1.0 / d.dt
    assert abs(s.pre - sd.motion.phases.t_pre * rate) <= 2.0
    assert abs(s.end - sd.motion.phases.t_end * rate) <= 2.0
    assert s.start < s.pre < s.end


def test_segmentation_of_known_phase_trajectory():
    d = smooth_tracks(known_phase_demo(100.0, 0.0005, 0))
    s = segment(d.t, d.fingertips, d.hand_position)
    assert abs(s.pre - 100) <= 3 and abs(s.end - 150) <= 4
