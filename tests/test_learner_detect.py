"""Demonstration detection from track streams: starts, ends, and every way a demonstration goes wrong."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from services.learner.detect import DemonstrationDetector, DetectorConfig, Ended, Failed, Started
from tests.learner_fixtures import concatenate, feed, grasp_demo, reversed_demo, track_stream


def kinds(events):
    return [type(e).__name__ for e in events]


def stereo(seed=0):
    return grasp_demo(rate_hz=25.0, noise_m=0.002, seed=seed)


def test_one_demonstration_is_cut_out_with_its_object():
    demo = stereo()
    events = feed(DemonstrationDetector(), track_stream(demo, t0_ns=5_000_000_000))
    assert kinds(events) == ["Started", "Ended"]
    ended = events[1]
    assert ended.object_label == "cylinder_medium"
    assert np.allclose(ended.demonstration.object_position, demo.object_position)
    first = int(round((ended.t0_ns - 5_000_000_000) / 4e7))
    assert first * 0.04 < 0.3, "the window starts before the motion onset (t_start = 0.3 s)"
    frames = ended.demonstration.n_frames
    assert np.allclose(ended.demonstration.fingertips, demo.fingertips[first:first + frames])
    assert ended.demonstration.t[-1] > 1.5 - first * 0.04, "the window holds the whole enclose phase"


def test_back_to_back_demonstrations_with_a_return_between():
    demo = stereo()
    events = feed(DemonstrationDetector(), track_stream(concatenate(demo, reversed_demo(demo), stereo(1))))
    assert kinds(events) == ["Started", "Ended", "Started", "Ended"]
    assert events[0].demonstration_id != events[2].demonstration_id


def test_hand_that_never_reaches_the_object_fails():
    demo = stereo()
    direction = demo.hand_position[-1] - demo.hand_position[0]
    far = replace(demo, object_position=demo.hand_position[-1] + 0.5 * direction / np.linalg.norm(direction))
    events = feed(DemonstrationDetector(), track_stream(far))
    assert kinds(events) == ["Started", "Failed"]
    assert events[1].code == "far_from_object" and "never reached" in events[1].reason


def test_aborted_demonstration_fails_and_the_next_one_works():
    demo = stereo()
    k = int(1.0 / 0.04)  # the hand is well on its way at 1.0 s, then goes back
    half = replace(demo, t=demo.t[:k], hand_position=demo.hand_position[:k], fingertips=demo.fingertips[:k])
    events = feed(DemonstrationDetector(), track_stream(concatenate(half, reversed_demo(half), demo)))
    assert kinds(events) == ["Started", "Failed", "Started", "Ended"]
    assert events[1].code == "withdrew" and "aborted" in events[1].reason


def test_lost_hand_fails_short_fingertip_gaps_do_not():
    demo = stereo()
    lost = feed(DemonstrationDetector(), track_stream(demo, lost_hand=slice(20, 45)))
    assert kinds(lost) == ["Started", "Failed"] and lost[1].code == "lost"
    gappy = feed(DemonstrationDetector(), track_stream(demo, lost_fingers=slice(20, 24)))
    assert kinds(gappy) == ["Started", "Ended"]
    assert gappy[1].gaps["fingertips"] == 4
    assert np.isnan(gappy[1].demonstration.fingertips).any()


def test_no_fingertips_at_all_fails_with_the_reason():
    events = feed(DemonstrationDetector(), track_stream(stereo(), lost_fingers=slice(0, 10_000)))
    assert kinds(events) == ["Started", "Failed"]
    assert "fingertip" in events[1].reason


def test_never_ending_motion_times_out():
    t = np.arange(0, 6, 0.04)
    hand = np.stack([0.3 + 0.1 * np.sin(3 * t), 0.1 * np.cos(3 * t), np.full_like(t, 0.9)], axis=1)
    demo = replace(stereo(), t=t, hand_position=hand, fingertips=hand[:, None, :] + np.full((1, 5, 3), 0.05),
                   object_position=None)
    events = feed(DemonstrationDetector(DetectorConfig(max_duration_s=3.0)), track_stream(demo))
    assert kinds(events)[:2] == ["Started", "Failed"] and events[1].code == "timeout"
    assert all(e.code == "timeout" for e in events if isinstance(e, Failed)), "it keeps going, and keeps failing"


def test_out_of_order_samples_are_dropped_and_counted():
    detector = DemonstrationDetector()
    messages = track_stream(stereo())
    hand = [m for m in messages if type(m).__name__ == "HandTrack"]
    events = feed(detector, messages[:60] + [hand[3]] + messages[60:])
    assert detector.out_of_order == 1
    assert kinds(events) == ["Started", "Ended"]
    assert isinstance(events[0], Started) and isinstance(events[1], Ended) and not isinstance(events[1], Failed)


def test_a_simulator_reset_restarts_the_clock_and_the_next_demonstration_works():
    """Simulation time jumps back to 0 on a reset (robot_sim ``sim/reset``): a demonstration cut
    short by it fails with code ``reset``, and the one after the reset is detected (its stamps
    lie before those already seen, so plain out-of-order dropping would ignore it)."""
    detector = DemonstrationDetector()
    demo = stereo()
    k = int(1.0 / 0.04)
    half = replace(demo, t=demo.t[:k], hand_position=demo.hand_position[:k], fingertips=demo.fingertips[:k])
    events = feed(detector, track_stream(demo, t0_ns=20_000_000_000) + track_stream(half, t0_ns=40_000_000_000)
                  + track_stream(stereo(1), t0_ns=0))
    assert kinds(events) == ["Started", "Ended", "Started", "Failed", "Started", "Ended"]
    assert events[3].code == "reset" and "reset" in events[3].reason
    assert detector.resets == 1 and detector.out_of_order == 0
    assert events[5].t0_ns < 2_000_000_000, "the demonstration after the reset is cut on the new clock"


def test_a_whole_synthetic_demonstration_is_one_window():
    """grasp.synth's full cycle (reach, grasp, lift, place, release, return) twice in a row, as
    perception would track it with the object moving with the hand: one window per grasp (a
    return that happens to head toward the object first ends as far_from_object, never learned)."""
    from bench.demos import synthetic_demo
    from bench.learner import stereo_stream
    from grasp.taxonomy import TABLE_8_2_TYPES

    rng = np.random.default_rng(0)
    for n, grasp_type in enumerate(TABLE_8_2_TYPES):
        detector = DemonstrationDetector()
        first, _, _ = stereo_stream(synthetic_demo(grasp_type, seed=n, mode="stereo"), 0, rng)
        second, _, _ = stereo_stream(synthetic_demo(grasp_type, seed=100 + n, mode="stereo"),
                                     first[-1].stamp_ns + 40_000_000, rng)
        events = feed(detector, first + second)
        assert kinds(events).count("Ended") == 2, (grasp_type, kinds(events))
        assert all(e.code == "far_from_object" for e in events if isinstance(e, Failed)), grasp_type
