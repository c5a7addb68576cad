"""Labelling, particle filter, mean shift and AR(2) on rendered hands with known fingertips."""

import numpy as np
import pytest

from services.perception.ar2 import AR2, FingertipMotionModel, fit_ar2, link_lengths
from services.perception.fingertip_pf import FingertipParticleFilter, contour_distance_map
from services.perception.fingertips import FingertipTracker, TrackerConfig
from services.perception.labelling import label_fingertips, select_candidates, sweep_order
from services.perception.meanshift import mean_shift
from tests.test_perception_scenes import HandScene


@pytest.fixture(scope="module", params=["right", "left"])
def scene(request):
    s = HandScene(handedness=request.param)
    s.handedness = request.param
    yield s
    s.close()


def test_labelling_orders_the_five_fingertips_of_an_open_hand(scene):
    view = scene.render(cameras=("left",))[0]
    tracker = FingertipTracker(TrackerConfig(handedness=scene.handedness))
    estimate = tracker.process(view.image)
    assert estimate.initialised and estimate.reinitialised and not estimate.lost.any()
    error = np.linalg.norm(estimate.uv - view.tips_uv, axis=1)
    assert error.max() < 5.0, f"fingertip i must be labelled as finger i, errors {error.round(1)}"


def test_line_sweep_is_thumb_first_and_counter_clockwise_for_a_right_hand():
    centre = np.array([100.0, 200.0])
    # thumb right and low, then index, middle, ring, pinkie sweeping over the top to the left
    tips = np.array([[190.0, 170.0], [140.0, 80.0], [100.0, 70.0], [70.0, 80.0], [40.0, 110.0]])
    shuffled = tips[[3, 0, 4, 1, 2]]
    assert np.array_equal(label_fingertips(shuffled, centre, "right"), tips)
    mirrored = tips * [-1, 1] + [200, 0]
    assert np.array_equal(label_fingertips(mirrored[[2, 4, 0, 3, 1]], centre * [-1, 1] + [200, 0], "left"), mirrored)
    with pytest.raises(ValueError):
        sweep_order(tips, centre, "both")


@pytest.mark.parametrize("motion", ["translate", "rotate", "depth"])
def test_tracker_follows_a_rendered_sequence(scene, motion):
    tracker = FingertipTracker(TrackerConfig(handedness=scene.handedness))
    errors, reinit = [], 0
    frames = 16
    for t in range(frames):
        a = t / (frames - 1)
        pose = {
            "translate": dict(position=(0.03 * np.sin(2 * np.pi * a), 0.0, -0.045 + 0.015 * np.sin(np.pi * a))),
            "rotate": dict(roll=0.4 * np.sin(np.pi * a)),
            "depth": dict(position=(0.0, -0.12 * np.sin(np.pi * a), -0.045)),
        }[motion]
        view = scene.render(cameras=("left",), **pose)[0]
        estimate = tracker.process(view.image)
        reinit += estimate.reinitialised and t > 0
        errors.append(np.linalg.norm(estimate.uv - view.tips_uv, axis=1))
    errors = np.array(errors)
    assert errors.mean() < 3.0 and np.percentile(errors, 95) < 6.0, errors.round(1)
    assert reinit == 0


def test_tracker_radius_follows_the_hand_towards_the_camera(scene):
    tracker = FingertipTracker(TrackerConfig(handedness=scene.handedness))
    first = scene.render(cameras=("left",))[0]
    start = np.median(tracker.process(first.image).radius)
    for t in range(1, 12):
        view = scene.render(cameras=("left",), position=(0.0, -0.015 * t, -0.045))[0]
        estimate = tracker.process(view.image)
    growth = view.tip_radius_px[0] / first.tip_radius_px[0]
    assert np.median(estimate.radius) / start == pytest.approx(growth, rel=0.07)


def test_particle_filter_converges_on_a_synthetic_observation_sequence():
    rng = np.random.default_rng(0)
    truth = np.array([[300.0, 200.0], [250.0, 110.0], [210.0, 100.0], [170.0, 110.0], [140.0, 140.0]])
    pf = FingertipParticleFilter(seed=1)
    pf.initialise(truth + [12.0, -8.0], spread_px=3.0)
    order = np.arange(5)
    for t in range(12):
        truth = truth + [1.5, 0.5]
        bins = np.vstack([truth + rng.normal(0, 0.5, truth.shape), [[60.0, 400.0]]])
        distance_map = contour_distance_map(bins[:5], order, (480, 640))
        pf.resample()
        pf.predict(np.zeros((5, 2)))
        pf.weigh(bins, distance_map)
    assert np.linalg.norm(pf.estimate() - truth, axis=1).max() < 2.0


def test_mean_shift_converges_to_the_peak_and_its_spread():
    yy, xx = np.mgrid[0:120, 0:120]
    density = np.exp(-((xx - 60.3) ** 2 + (yy - 47.8) ** 2) / (2 * 5.0**2)).astype(np.float32)
    mode = mean_shift(density, np.array([[66.0, 42.0]]), np.array([3.0]))
    assert np.linalg.norm(mode.centres[0] - [60.3, 47.8]) < 0.1
    assert mode.sigmas[0] == pytest.approx(5.0, rel=0.1), "Eq 5.18 with c = 2 recovers the peak's spread"


def test_ar2_fit_recovers_a_known_model_and_predicts_displacements():
    rng = np.random.default_rng(2)
    A1, A2 = np.diag([1.6, 1.5]), np.diag([-0.7, -0.6])
    seqs = []
    for _ in range(5):
        q = np.zeros((300, 2))
        for t in range(2, 300):
            q[t] = A1 @ q[t - 1] + A2 @ q[t - 2] + rng.normal(0, 0.1, 2)
        seqs.append(q + [5.0, -3.0])
    model = fit_ar2(seqs)
    assert np.abs(model.A1 - A1).max() < 0.08 and np.abs(model.A2 - A2).max() < 0.08
    assert model.b0 == pytest.approx([0.1, 0.1], rel=0.2)
    cv = FingertipMotionModel(AR2.constant_velocity(5, 1.0), AR2.constant_velocity(2, 1.0))
    tips = np.array([[300.0, 200.0], [250.0, 110.0], [210.0, 100.0], [170.0, 110.0], [140.0, 140.0]])
    # a pure translation continues as a translation
    step = cv.displacement(tips + 2.0, tips, link_lengths(tips))
    assert np.allclose(step, 2.0)
    # an opening hand keeps opening: the total link length keeps growing, about as extrapolated
    centre = tips.mean(axis=0)
    opened = centre + 1.02 * (tips - centre)
    predicted = opened + cv.displacement(opened, tips, link_lengths(tips))
    assert link_lengths(predicted).sum() == pytest.approx(1.04 * link_lengths(tips).sum(), rel=0.005)


def test_shipped_motion_model_loads():
    model = FingertipMotionModel.load()
    assert model.links.A1.shape == (5, 5) and model.mean.A1.shape == (2, 2)


def test_border_runs_count_where_a_blob_leaves_the_image():
    from services.perception.labelling import border_runs, whole_hand_in_view

    mask = np.zeros((40, 60), np.uint8)
    mask[10:30, 20:40] = 255
    assert border_runs(mask) == 0
    mask[25:, 28:32] = 255  # the forearm leaves at the bottom
    assert border_runs(mask) == 1 and whole_hand_in_view(mask)
    mask[:12, 22:25] = 255  # a finger cut by the top border
    assert border_runs(mask) == 2 and not whole_hand_in_view(mask)


def test_a_hand_whose_fingertips_the_border_cuts_off_is_not_initialised(scene):
    view = scene.render(cameras=("left",))[0]
    top = int(view.tips_uv[1:, 1].min()) + 4
    image = np.roll(view.image, -top, axis=0)  # the image border now cuts the four fingers' tips
    tracker = FingertipTracker(TrackerConfig(handedness=scene.handedness))
    estimate = tracker.process(image)
    assert not estimate.initialised and estimate.lost.all()
    assert tracker.process(view.image).initialised, "the whole hand initialises"


def test_with_the_hands_depth_the_fingertip_radius_follows_f_r_over_z(scene):
    tracker = FingertipTracker(TrackerConfig(handedness=scene.handedness))
    view = scene.render(cameras=("left",))[0]
    start = np.median(tracker.process(view.image, depth_m=0.8).radius)
    for _ in range(3):  # the same image, but the hand is said to be at half the depth
        estimate = tracker.process(view.image, depth_m=0.4)
    band = tracker.config.radius_band
    assert 2 * start * (1 - band) - 0.1 <= np.median(estimate.radius) <= 2 * start * (1 + band) + 0.1


def test_a_track_with_swapped_fingers_is_reacquired_on_the_open_hand(scene):
    view = scene.render(cameras=("left",))[0]
    tracker = FingertipTracker(TrackerConfig(handedness=scene.handedness))
    assert tracker.process(view.image).initialised
    tracker.tips = tracker.tips[[0, 2, 1, 4, 3]].copy()  # index/middle and ring/pinkie swapped
    tracker.previous = tracker.tips.copy()
    tracker.pf.initialise(tracker.tips)
    for _ in range(tracker.config.reacquire_every):
        estimate = tracker.process(view.image, suspect=True)  # the other view found no partners
    error = np.linalg.norm(estimate.uv - view.tips_uv, axis=1)
    assert estimate.reinitialised and estimate.restarted and error.max() < 5.0, error.round(1)
    again = tracker.process(view.image)
    assert not again.reinitialised and not again.restarted and np.linalg.norm(again.uv - view.tips_uv, axis=1).max() < 5.0


def test_one_fingertip_arc_gives_one_candidate():
    centre = np.array([100.0, 200.0])
    tips = np.array([[190.0, 170.0], [140.0, 80.0], [100.0, 70.0], [70.0, 80.0], [40.0, 110.0]])
    peaks = np.vstack([tips, tips[0] + [0.0, 14.0]])  # the thumb's arc leaves a second peak a radius below
    values = np.array([5.0, 4.0, 4.0, 4.0, 1.0, 4.5])
    chosen = select_candidates(peaks, values, centre, palm_radius=40.0, tip_radius=8.0)
    assert sorted(chosen.tolist()) == [0, 1, 2, 3, 4]
    assert 5 in select_candidates(peaks, values, centre, palm_radius=40.0).tolist(), "without a radius: the strongest"


def test_a_forearm_whose_palm_the_border_cuts_is_not_initialised(scene):
    view = scene.render(cameras=("left",))[0]
    tracker = FingertipTracker(TrackerConfig(handedness=scene.handedness))
    assert tracker.process(view.image).initialised
    palm_y = int(np.rint(tracker.palm[1]))
    image = np.roll(view.image, -palm_y, axis=0)  # the top border now cuts through the palm centre
    image[-palm_y:] = view.image[:1].mean(axis=(0, 1)).astype(np.uint8)  # background, no wrapped-round fingers
    tracker = FingertipTracker(TrackerConfig(handedness=scene.handedness))
    estimate = tracker.process(image)
    assert not estimate.initialised and estimate.lost.all()


def test_fan_angle_is_the_arc_the_points_cover_around_the_centre():
    from services.perception.fingertips import fan_angle

    centre = np.zeros(2)
    fan = np.array([[np.cos(a), -np.sin(a)] for a in np.radians([0.0, 30.0, 60.0, 90.0, 120.0])])
    assert fan_angle(fan, centre) == pytest.approx(np.radians(120.0))
    assert fan_angle(fan[:2], centre) == pytest.approx(np.radians(30.0))
    assert fan_angle(fan[:1], centre) == 0.0


def test_a_hand_less_open_than_the_first_one_is_not_reacquired(scene):
    view = scene.render(cameras=("left",))[0]
    tracker = FingertipTracker(TrackerConfig(handedness=scene.handedness))
    assert tracker.process(view.image).initialised
    tracker.open_reach /= 0.8  # the first open hand reached farther: this one is closing, its tips may be knuckles
    swapped = tracker.tips[[0, 2, 1, 4, 3]].copy()
    tracker.tips, tracker.previous = swapped.copy(), swapped.copy()
    tracker.pf.initialise(swapped)
    for _ in range(tracker.config.reacquire_every):
        estimate = tracker.process(view.image, suspect=True)
    error = np.linalg.norm(estimate.uv - view.tips_uv, axis=1)
    assert error.max() > 5.0, "the track stays swapped: the less open hand was not adopted"


def test_a_lost_finger_does_not_move_on_its_own(scene):
    view = scene.render(cameras=("left",))[0]
    tracker = FingertipTracker(TrackerConfig(handedness=scene.handedness))
    assert tracker.process(view.image).initialised
    tracker.open_reach *= 10.0  # no re-acquisition of the open hand: the lost finger alone
    start = tracker.palm.copy()  # on the palm: the thumb is lost there (its ring is all skin)
    tracker.tips[0], tracker.previous[0] = start, start - [15.0, 0.0]  # and it was moving 15 px a frame
    tracker.pf.initialise(tracker.tips)
    path, lost = [], []
    for _ in range(8):
        estimate = tracker.process(view.image)
        path.append(estimate.uv[0].copy())
        lost.append(bool(estimate.lost[0]))
    assert any(lost), "a thumb on the palm is lost"
    when = lost.index(True)
    drift = np.linalg.norm(path[-1] - path[when])
    assert drift < 0.5 * np.median(estimate.radius), f"the lost thumb went on {drift:.0f} px in a still image"
    seen = np.linalg.norm(estimate.uv[1:] - view.tips_uv[1:], axis=1)
    assert seen.max() < 5.0, seen.round(1)


def _surround_with_skin(image: np.ndarray, tip: np.ndarray, radius: float, skin: np.ndarray, background: np.ndarray) -> np.ndarray:
    """The image with a fingertip's surroundings skin (its neighbour finger behind it): background
    from 1.1 to 1.4 radii around ``tip``, skin from 1.4 to 2.5 radii."""
    out = image.copy()
    ys, xs = np.mgrid[: image.shape[0], : image.shape[1]]
    d = np.hypot(xs - tip[0], ys - tip[1])
    out[(d >= 1.1 * radius) & (d < 1.4 * radius)] = background
    out[(d >= 1.4 * radius) & (d < 2.5 * radius)] = skin
    return out


def test_a_fingertip_seen_in_front_of_skin_stays_tracked_as_it_bends(scene):
    """A fingertip with skin all round (its neighbour finger behind it, as when the reaching hand
    turns its fingers down and closes them) that keeps its fingertip's density where the hand took
    it is tracked, not lost: reported lost, it was lost in both views (the stereo pair confirms only
    fingers both track) through the reach and closing of the grasps, 2-10 px from its tip."""
    view = scene.render(cameras=("left",))[0]
    tracker = FingertipTracker(TrackerConfig(handedness=scene.handedness))
    assert tracker.process(view.image).initialised
    tracker.open_reach *= 10.0  # no re-acquisition of the open hand: the fingers' own tracks alone
    x, y = np.rint(tracker.palm).astype(int)
    skin, background = view.image[y, x].copy(), view.image[2, 2].copy()
    errors, lost = [], []
    for a in np.linspace(0.02, 0.4, 14):  # the pinkie alone bends: it moves, the hand does not
        view = scene.render(cameras=("left",), flexion=(0.0, 0.0, 0.0, 0.0, a))[0]
        image = _surround_with_skin(view.image, view.tips_uv[4], view.tip_radius_px[4], skin, background)
        estimate = tracker.process(image)
        errors.append(np.linalg.norm(estimate.uv - view.tips_uv, axis=1))
        lost.append(estimate.lost.copy())
    errors, lost = np.array(errors), np.array(lost)
    moved = np.linalg.norm(view.tips_uv[4] - scene.render(cameras=("left",))[0].tips_uv[4])
    assert moved > 2 * view.tip_radius_px[4], f"the pinkie bent only {moved:.0f} px"
    assert not lost[:, 4].any(), f"a fingertip seen in front of skin is tracked: lost {lost[:, 4].astype(int)}"
    # moved with the still hand, and re-initialised on the nearest bin that ends a finger, it was 20-60 px off
    assert errors[:, 4].max() < 0.3 * view.tip_radius_px[4], f"the pinkie fell behind: {errors[:, 4].round(1)}"
    assert not lost[:, :4].any() and errors[:, :4].max() < 5.0, errors[:, :4].round(1)


def test_a_re_initialisation_on_a_less_open_hand_keeps_the_first_hands_reach(scene):
    def hand(curl: float) -> np.ndarray:
        return scene.render(cameras=("left",), flexion=(0.0, curl, curl, curl, curl))[0].image

    tracker = FingertipTracker(TrackerConfig(handedness=scene.handedness))
    assert tracker.process(hand(0.0)).initialised
    first = tracker.open_reach
    tracker.initialised = False  # the track dropped: initialise again on the next open hand
    assert tracker.process(hand(0.25)).initialised, "a hand nearly as open as the first one"
    assert tracker.open_reach == pytest.approx(first)
    tracker.initialised = False
    # at 0.77 of the first hand's reach, 0.87 of the last one's: its fingertips may be knuckles
    assert not tracker.process(hand(0.4)).initialised


def test_a_re_acquired_hand_has_each_finger_as_open_as_the_open_hands(scene):
    from dataclasses import replace

    view = scene.render(cameras=("left",))[0]
    tracker = FingertipTracker(TrackerConfig(handedness=scene.handedness))
    first = tracker._detect_open_hand(view.image)
    assert tracker.process(view.image).initialised
    reach = tracker.config.min_openness

    def with_pinkie_at(fraction: float):
        tips = first.tips.copy()
        tips[4] = first.palm + fraction * (first.tips[4] - first.palm)
        return replace(first, tips=tips)

    for fraction, adopted in ((0.7, False), (1.3, False), (0.95, True)):
        hand = with_pinkie_at(fraction)
        if not adopted:
            # on the mean of the five fingers this hand is as open as the first one
            assert np.mean(hand.reach) > reach * np.mean(first.reach)
        tracker.initialised = False
        tracker._detect_open_hand = lambda rgb, hand=hand: hand
        assert tracker.process(view.image).initialised == adopted, f"pinkie at {fraction} of its reach"


def test_fingers_none_of_which_is_seen_move_with_the_hand(scene):
    view = scene.render(cameras=("left",))[0]
    tracker = FingertipTracker(TrackerConfig(handedness=scene.handedness))
    start = tracker.process(view.image).uv
    empty = np.full_like(view.image, view.image[2, 2])  # the hand hidden: no skin in the view
    step = np.array([12.0, -5.0])
    estimate = tracker.process(empty, hand_step_px=step)
    assert estimate.lost.all()
    assert np.allclose(estimate.uv, start + step), "carried with the stereo hand's image motion"
    assert np.allclose(tracker.process(empty).uv, start + step), "without the hand's motion: held"
