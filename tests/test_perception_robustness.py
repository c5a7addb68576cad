"""Bad input never crashes perception: black, saturated, missing and out-of-order frames; no hand."""

import numpy as np
import pytest

from proto import CameraFrame
from services.perception.fingertips import FingertipTracker
from services.perception.pipeline import Perception, usable
from services.perception.__main__ import SetAssembler
from tests.test_perception_scenes import HandScene

NAMES = ("left_wide", "left_foveal", "right_wide", "right_foveal")


def frame(name: str, image: np.ndarray, stamp: int = 0, seq: int = 0, K=None, T=None) -> CameraFrame:
    eye, kind = name.split("_")
    return CameraFrame(stamp_ns=stamp, frame="base", eye=eye, kind=kind, set_seq=seq, image=image,
                       K=np.array([[500.0, 0, 319.5], [0, 500, 239.5], [0, 0, 1]]) if K is None else K,
                       T_base_cam=np.eye(4) if T is None else T)


@pytest.fixture(scope="module")
def hand_views():
    scene = HandScene()
    try:
        yield scene.render()
    finally:
        scene.close()


def stereo_set(views, stamp=0, seq=0):
    (left, right) = views
    return {f"{eye}_{kind}": frame(f"{eye}_{kind}", v.image, stamp, seq, v.K, v.T_base_cam)
            for eye, v in (("left", left), ("right", right)) for kind in ("wide", "foveal")}


@pytest.mark.parametrize("value", [0, 255])
def test_black_and_saturated_images_are_reported_lost(value):
    perception = Perception(priors=[])
    image = np.full((480, 640, 3), value, np.uint8)
    result = perception.process({n: frame(n, image) for n in NAMES})
    assert result.hand.lost and result.fingertips.lost.all() and result.gaze_target is None
    assert not usable(frame("left_wide", image))


def test_no_hand_in_view_then_the_hand_appears(hand_views):
    perception = Perception(priors=[])
    empty = np.full((480, 640, 3), 40, np.uint8)
    for k in range(3):
        result = perception.process({n: frame(n, empty, k) for n in NAMES})
        assert result.hand.lost and result.fingertips.lost.all()
    result = perception.process(stereo_set(hand_views, 10))
    assert not result.fingertips.lost.any() and result.fingertips.reinitialised
    tips = hand_views[0].tips
    assert np.linalg.norm(result.fingertips.position - tips, axis=1).max() < 0.01
    assert not result.hand.lost


def test_a_missing_camera_only_loses_what_needs_it(hand_views):
    perception = Perception(priors=[])
    frames = stereo_set(hand_views)
    del frames["right_foveal"]
    result = perception.process(frames)
    assert result.fingertips.lost.all(), "no triangulation from one foveal view"
    assert result.views["left"].initialised, "the left view still tracks"
    assert not result.hand.lost


def test_odd_images_do_not_crash(hand_views):
    perception = Perception(priors=[])
    odd = {
        "left_wide": frame("left_wide", np.zeros((4, 4, 3), np.uint8)),
        "right_wide": frame("right_wide", np.random.default_rng(0).integers(0, 256, (480, 640, 3), dtype=np.uint8)),
        "left_foveal": frame("left_foveal", np.zeros((480, 640, 3), np.uint8)),
    }
    result = perception.process(odd)
    assert result.fingertips.lost.all()
    with pytest.raises(ValueError):
        FingertipTracker().process(np.zeros((480, 640), np.uint8))


def test_a_dropped_frame_and_a_repeated_frame_keep_the_track(hand_views):
    perception = Perception(priors=[])
    first = perception.process(stereo_set(hand_views, 0))
    again = perception.process(stereo_set(hand_views, 80_000_000))  # two sets later, same scene
    assert not again.fingertips.lost.any()
    assert np.abs(again.fingertips.position - first.fingertips.position).max() < 0.003


def test_set_assembler_drops_out_of_order_frames_and_detects_a_reset():
    import threading

    stop = threading.Event()
    assembler = SetAssembler(timeout_s=0.05)
    image = np.zeros((16, 16, 3), np.uint8)
    for name in NAMES:
        assembler.add(frame(name, image, stamp=2_000_000_000, seq=50))
    frames, reset = assembler.take(stop)
    assert len(frames) == 4 and not reset
    assert not assembler.add(frame("left_wide", image, stamp=1_960_000_000, seq=49)), \
        "a late frame of an older set is dropped (the service acknowledges it for lockstep)"
    assert assembler.out_of_order == 1 and not assembler.pending
    assert assembler.add(frame("left_wide", image, stamp=40_000_000, seq=1))  # the simulator was reset
    frames, reset = assembler.take(stop)  # incomplete: processed after the timeout
    assert reset and list(frames) == ["left_wide"]
