"""Demonstration detection from track streams: starts, ends, and every way a demonstration goes wrong."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from grasp.learn import learn_primitive
from proto import FingertipTrack, HandTrack, ObjectTrack
from services.learner.detect import DemonstrationDetector, DetectorConfig, Ended, Failed, Started, bridgeable_stretch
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


def test_an_object_hidden_once_the_demonstration_runs_keeps_its_last_estimate():
    demo = stereo()
    messages = track_stream(demo)
    hidden_from = next(m.stamp_ns for m in messages if isinstance(m, HandTrack) and m.stamp_ns > 1.0e9)
    for m in messages:  # from 1 s on perception reports no object (the hand hides it)
        if isinstance(m, ObjectTrack) and m.stamp_ns >= hidden_from:
            m.labels, m.shapes, m.center = [], [], np.zeros((0, 3))
            m.size, m.confidence = np.zeros((0, 3)), np.zeros(0)
    events = feed(DemonstrationDetector(), messages)
    assert kinds(events) == ["Started", "Ended"]
    assert events[1].object_label == "cylinder_medium"
    assert np.allclose(events[1].demonstration.object_position, demo.object_position)
    # between demonstrations the stream is taken as it is: no object, none known
    detector = DemonstrationDetector()
    detector.on_objects(demo.object_position[None], ["cylinder_medium"])
    detector.on_objects(np.zeros((0, 3)), [])
    assert detector._nearest_object(demo.hand_position[0]) is None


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


def test_fingertips_lost_on_the_approach_fail_as_an_unseen_grasp():
    demo = stereo()
    hand = demo.hand_position
    to_go = np.linalg.norm(hand - hand[-1], axis=1)
    k = int(np.argmax(to_go < 0.3))  # lost 30 cm before the hand's rest: before the preshape
    events = feed(DemonstrationDetector(), track_stream(demo, lost_fingers=slice(k, 10_000)))
    assert kinds(events) == ["Started", "Failed"]
    assert events[1].code == "lost" and "did not see the grasp" in events[1].reason
    late = int(np.argmax(to_go < 0.1))  # lost 10 cm before: learned, with the unseen part recorded
    events = feed(DemonstrationDetector(), track_stream(demo, lost_fingers=slice(late, 10_000)))
    assert kinds(events) == ["Started", "Ended"]
    assert 0.05 < events[1].gaps["unseen_approach_m"] < 0.15


def test_fingertip_messages_still_on_their_way_are_no_unseen_approach():
    demo = stereo()
    hand = demo.hand_position
    late = int(np.argmax(np.linalg.norm(hand - hand[-1], axis=1) < 0.3))
    stamps = {m.stamp_ns for m in track_stream(demo) if isinstance(m, HandTrack)}
    cut = sorted(stamps)[late]
    # the fingertip track's messages from 30 cm before the rest on have not arrived yet
    messages = [m for m in track_stream(demo) if not (isinstance(m, FingertipTrack) and m.stamp_ns >= cut)]
    events = feed(DemonstrationDetector(), messages)
    assert events and isinstance(events[-1], (Ended, Failed))
    assert not (isinstance(events[-1], Failed) and events[-1].code == "lost"), events[-1]


def _lose(messages: list, finger: int, frames: range) -> list:
    """The stream with one fingertip lost in the given frames (counted in FingertipTracks)."""
    tracks = [m for m in messages if isinstance(m, FingertipTrack)]
    for k in frames:
        tracks[k].lost = tracks[k].lost.copy()
        tracks[k].lost[finger] = True
    return messages


def test_fingertips_never_all_tracked_at_once_still_make_a_demonstration():
    demo = stereo()
    n = demo.n_frames
    messages = _lose(_lose(track_stream(demo), 0, range(0, n // 2)), 4, range(n // 2, n))
    events = feed(DemonstrationDetector(), messages)
    assert kinds(events) == ["Started", "Ended"]
    tips = events[1].demonstration.fingertips
    assert not np.isfinite(tips).all(axis=(1, 2)).any(), "no frame has all five"
    assert (np.isfinite(tips).all(axis=2).sum(axis=0) >= 2).all()


def test_a_fingertip_glimpsed_after_a_long_gap_or_far_from_the_hand_is_dropped():
    demo = stereo()
    n = demo.n_frames
    glimpse = range(40, 42)  # the index seen again after more than MAX_GAP_S lost
    messages = _lose(track_stream(demo), 1, [k for k in range(n // 3, n) if k not in glimpse])
    tracks = [m for m in messages if isinstance(m, FingertipTrack)]
    tracks[5].position = tracks[5].position.copy()
    tracks[5].position[2] += 1.0  # the middle fingertip a metre off: a mismatch, not a finger
    events = feed(DemonstrationDetector(), messages)
    assert kinds(events) == ["Started", "Ended"]
    ended = events[1]
    first = int(round(ended.t0_ns / 4e7))
    index = np.isfinite(ended.demonstration.fingertips[:, 1]).all(axis=1)
    assert first == 0 and ended.demonstration.n_frames > glimpse.stop
    assert index[:n // 3].all() and not index[n // 3:].any()
    assert not np.isfinite(ended.demonstration.fingertips[5, 2]).any()
    assert np.nanmax(np.linalg.norm(ended.demonstration.fingertips - ended.demonstration.hand_position[:, None], axis=2)) < 0.4
    learn_primitive(ended.demonstration)  # the gaps left are ones gap filling bridges


def test_bridgeable_stretch_keeps_the_longest_run_gap_filling_can_bridge():
    t = np.arange(20) * 0.1
    valid = np.zeros(20, bool)
    valid[[0, 1, 2, 3, 10, 11, 12, 13, 14, 19]] = True
    assert np.flatnonzero(bridgeable_stretch(t, valid, 0.45)).tolist() == [10, 11, 12, 13, 14]
    assert np.flatnonzero(bridgeable_stretch(t, valid, 0.7)).tolist() == [0, 1, 2, 3, 10, 11, 12, 13, 14, 19]
    assert not bridgeable_stretch(t, np.zeros(20, bool), 0.5).any()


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


def test_one_stray_hand_sample_is_no_withdrawal():
    demo = stereo()
    messages = track_stream(demo)
    hands = [m for m in messages if isinstance(m, HandTrack)]
    hands[30].position = hands[30].position + np.array([0.0, 0.0, 0.9])  # a mismatched triangulation
    events = feed(DemonstrationDetector(), messages)
    assert kinds(events) == ["Started", "Ended"]
