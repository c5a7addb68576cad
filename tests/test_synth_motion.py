"""The human grasp motion generator: contacts, kinematic consistency, aperture, speed, variability."""

import numpy as np
import pytest

from grasp.humanhand import N_JOINTS, HumanHand
from grasp.objects import catalog, get_object
from grasp.synth import (
    FACING_YAW_LIMIT, LIFT_HEIGHT, OPEN_HOLD_S, REACH_PENETRATION_LIMIT, RELAX_S, _tips_in_sight,
    generate_demonstration, grip_aperture, minimum_jerk, palm_gap, reach_penetration, sample_mocap, sample_stereo,
)


def object_pose(obj, x=0.0, y=0.0, yaw=0.0):
    pose = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    pose[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    pose[:3, 3] = (x, y, obj.rest_height)
    return pose


def start_pose(x=-0.45, y=-0.25, z=0.15):
    """Hand resting near the demonstrator, palm down, fingers forward."""
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([[0, 0, -1], [0, 1, 0], [1, 0, 0]])
    pose[:3, 3] = (x, y, z)
    return pose


def demo(object_id, grasp_type, **kwargs):
    obj = get_object(object_id)
    return obj, generate_demonstration(grasp_type, obj, object_pose(obj), start_pose(), **kwargs)


def tip_gaps(obj, motion, index):
    """Fingertip sphere surface to object surface distance (..., 5) at sample(s) ``index``."""
    obj_pose = motion.object_pose[index]
    tips = np.einsum("...ji,...kj->...ki", obj_pose[..., :3, :3],
                     motion.fingertips_world[index] - obj_pose[..., None, :3, 3])
    return obj.signed_distance(tips) - HumanHand(motion.hand_scale).tip_radii


ALL_CASES = [(oid, t) for oid, m in sorted(catalog().items()) for t in m.grasp_types]


@pytest.mark.parametrize("object_id, grasp_type", ALL_CASES)
def test_involved_fingertips_touch_their_contacts_at_t_end(object_id, grasp_type):
    obj, m = demo(object_id, grasp_type, seed=3)
    i = m.index_at(m.phases.t_end)
    gaps = tip_gaps(obj, m, i)
    assert np.all(np.abs(gaps[m.involved]) < 1.5e-3), gaps * 1000
    assert np.all(gaps[~m.involved] > 2e-3), gaps * 1000
    # the contact points given with the motion are where the fingertips touch
    obj_pose = m.object_pose[i]
    contacts = (m.contacts_world - obj_pose[:3, 3]) @ obj_pose[:3, :3]
    assert np.all(np.abs(obj.signed_distance(contacts[m.involved])) < 1e-3)
    touching = m.fingertips_world[i, m.involved] - m.contacts_world[m.involved]
    np.testing.assert_allclose(np.linalg.norm(touching, axis=1),
                               HumanHand(m.hand_scale).tip_radii[m.involved], atol=1.5e-3)
    # palm on the object exactly for volar grasps
    gap = palm_gap(HumanHand(m.hand_scale), obj, np.linalg.inv(obj_pose) @ m.grasp_pose)
    assert (abs(gap) < 2.5e-3) if m.volar else (gap > 3e-3), gap


@pytest.mark.parametrize("hand_scale", [0.85, 1.15])
@pytest.mark.parametrize("object_id, grasp_type", [
    ("cylinder_large", "heavy_power_wrap"), ("sphere_small", "spherical_power"), ("box_large", "pinch"),
    ("disc_small", "circular_disk"), ("cylinder_small", "tripod"), ("box_medium", "thumb_4_finger"),
])
def test_other_hand_sizes_still_reach_the_object(object_id, grasp_type, hand_scale):
    obj, m = demo(object_id, grasp_type, hand_scale=hand_scale, seed=11)
    gaps = tip_gaps(obj, m, m.index_at(m.phases.t_end))
    assert np.all(np.abs(gaps[m.involved]) < 2e-3), gaps * 1000
    assert m.hand_length == pytest.approx(0.19 * hand_scale)


def test_motion_is_kinematically_consistent():
    _, m = demo("cylinder_medium", "medium_precision_wrap", hand_scale=0.92, seed=4)
    hand = HumanHand(0.92)
    n = len(m.t)
    assert m.finger_joints.shape == (n, N_JOINTS)
    assert m.hand_pose.shape == (n, 4, 4) and m.markers.shape == (n, 8, 3)
    assert hand.within_limits(m.finger_joints)
    np.testing.assert_allclose(hand.fingertips(m.finger_joints), m.fingertips_hand, atol=1e-12)
    world = np.einsum("nij,nkj->nki", m.hand_pose[:, :3, :3], m.fingertips_hand) + m.hand_pose[:, None, :3, 3]
    np.testing.assert_allclose(world, m.fingertips_world, atol=1e-12)
    markers_hand = hand.markers(m.finger_joints)
    np.testing.assert_allclose(
        np.einsum("nij,nkj->nki", m.hand_pose[:, :3, :3], markers_hand) + m.hand_pose[:, None, :3, 3],
        m.markers, atol=1e-12)
    np.testing.assert_allclose(np.diff(m.t), 1.0 / m.rate_hz)


@pytest.mark.parametrize("object_id, grasp_type", ALL_CASES)
def test_fingers_stay_out_of_the_object_and_the_table(object_id, grasp_type):
    obj, m = demo(object_id, grasp_type, seed=5)
    end = m.index_at(m.phases.t_end)
    gaps = tip_gaps(obj, m, np.arange(end + 1))
    assert gaps.min() > -2.5e-3, (gaps.min(axis=0) * 1000).round(1)
    table = m.object_pose[0, 2, 3] - obj.rest_height
    above_table = m.fingertips_world[:, :, 2] - table - HumanHand(m.hand_scale).tip_radii
    assert above_table.min() > -1e-3


@pytest.mark.parametrize("grasp_type, shape", [
    ("pinch", "box"), ("thumb_3_finger", "cylinder"), ("spherical_power", "sphere"),
    ("spherical_precision", "sphere"), ("tripod", "cylinder"), ("thumb_4_finger", "cylinder"),
    ("thumb_4_finger", "box"), ("pinch", "cylinder"),
])
def test_maximum_grip_aperture_timing_and_size(grasp_type, shape):
    peaks = []
    for size in ("small", "medium", "large"):
        _, m = demo(f"{shape}_{size}", grasp_type, seed=8)
        reach = (m.t >= m.phases.t_start) & (m.t <= m.phases.t_end)
        aperture = grip_aperture(m.fingertips_world[reach], m.involved)
        fraction = (m.t[reach][np.argmax(aperture)] - m.phases.t_start) / (m.phases.t_end - m.phases.t_start)
        assert 0.55 <= fraction <= 0.80, (size, fraction)
        assert m.phases.t_pre == pytest.approx(m.t[reach][np.argmax(aperture)])
        assert aperture.max() > aperture[-1] + 0.005      # the hand opens wider than the object
        peaks.append(aperture.max())
    assert peaks[0] < peaks[1] < peaks[2], peaks


@pytest.mark.parametrize("object_id, grasp_type", [
    ("cylinder_medium", "heavy_power_wrap"), ("cylinder_small", "heavy_power_wrap"), ("disc_large", "circular_power"),
])
def test_power_grasps_open_widest_late_in_the_reach(object_id, grasp_type):
    _, m = demo(object_id, grasp_type, seed=8)
    fraction = (m.phases.t_pre - m.phases.t_start) / (m.phases.t_end - m.phases.t_start)
    assert 0.55 <= fraction <= 0.80
    i_pre, i_end = m.index_at(m.phases.t_pre), m.index_at(m.phases.t_end)
    assert grip_aperture(m.fingertips_world[i_pre], m.involved) > grip_aperture(m.fingertips_world[i_end], m.involved)


def test_hand_speed_is_bell_shaped_with_zero_ends():
    for seed in range(4):
        _, m = demo("sphere_medium", "spherical_precision", seed=seed, speed=1.3)
        reach = (m.t >= m.phases.t_start) & (m.t <= m.phases.t_end)
        speed = np.linalg.norm(np.gradient(m.hand_position[reach], m.t[reach], axis=0), axis=1)
        assert speed[0] < 0.02 * speed.max() and speed[-1] < 0.05 * speed.max()
        rising, falling = np.diff(speed[: np.argmax(speed) + 1]), np.diff(speed[np.argmax(speed):])
        assert np.all(rising > -1e-6) and np.all(falling < 1e-6), "one single peak"
        peak_at = (m.t[reach][np.argmax(speed)] - m.phases.t_start) / (m.phases.t_end - m.phases.t_start)
        assert 0.35 < peak_at < 0.65


@pytest.mark.parametrize("object_id, grasp_type", [
    ("cylinder_medium", "thumb_4_finger"), ("sphere_medium", "spherical_precision"), ("box_small", "pinch"),
])
def test_digits_approach_perpendicular_to_the_surface(object_id, grasp_type):
    """Each digit's own movement (relative to the hand) ends along the contact's inward normal."""
    obj, m = demo(object_id, grasp_type, seed=2)
    end = m.index_at(m.phases.t_end)
    near_end = m.index_at(m.phases.t_end - 0.1 * (m.phases.t_end - m.phases.t_start))
    hand_in_object = np.linalg.inv(m.object_pose[end]) @ m.grasp_pose
    for digit in np.flatnonzero(m.involved):
        motion = hand_in_object[:3, :3] @ (m.fingertips_hand[end, digit] - m.fingertips_hand[near_end, digit])
        tip = hand_in_object[:3, :3] @ m.fingertips_hand[end, digit] + hand_in_object[:3, 3]
        normal = obj.surface_normal(obj.closest_surface_point(tip))
        assert np.dot(motion, -normal) / np.linalg.norm(motion) > 0.7, digit   # "approximately orthogonal"


def test_phases_lift_and_return():
    obj, m = demo("box_medium", "thumb_3_finger", seed=6)
    p = m.phases
    times = [p.t_start, p.t_pre, p.t_end, p.t_lift, p.t_lifted, p.t_place, p.t_release, p.t_return]
    assert all(a < b for a, b in zip(times, times[1:]))
    assert m.t[-1] >= p.t_return
    rest = m.object_pose[0]
    lifted = m.object_pose[m.index_at(p.t_lifted)]
    assert lifted[2, 3] - rest[2, 3] == pytest.approx(LIFT_HEIGHT, abs=1e-3)
    np.testing.assert_allclose(m.object_pose[m.index_at(p.t_place) + 1], rest, atol=1e-9)
    np.testing.assert_allclose(m.hand_pose[-1], m.hand_pose[0], atol=1e-9)
    # while carried, the object keeps its pose in the hand
    carried = m.index_at(0.5 * (p.t_lift + p.t_place))
    np.testing.assert_allclose(np.linalg.inv(m.hand_pose[carried]) @ m.object_pose[carried],
                               np.linalg.inv(m.grasp_pose) @ rest, atol=1e-9)


def test_same_seed_same_motion_other_seed_other_motion():
    _, a = demo("cylinder_medium", "tripod", seed=21)
    _, b = demo("cylinder_medium", "tripod", seed=21)
    _, c = demo("cylinder_medium", "tripod", seed=22)
    np.testing.assert_array_equal(a.fingertips_world, b.fingertips_world)
    assert a.phases == b.phases
    assert a.phases.t_end != c.phases.t_end
    n = min(len(a.t), len(c.t))
    assert np.max(np.abs(a.hand_position[:n] - c.hand_position[:n])) > 0.005
    assert np.max(np.linalg.norm(a.contacts_world - c.contacts_world, axis=1)) > 1e-4


def test_grasp_turns_to_face_the_demonstrator():
    obj = get_object("cylinder_medium")
    for start_y in (-0.4, 0.4):
        start = start_pose(x=-0.2, y=start_y)
        m = generate_demonstration("heavy_power_wrap", obj, object_pose(obj, yaw=1.0), start, seed=1)
        fingers = m.grasp_pose[:3, 2]
        to_object = m.grasp_pose[:3, 3] - start[:3, 3]
        assert np.dot(fingers[:2], to_object[:2]) / np.linalg.norm(to_object[:2]) > 0.7


def test_demonstration_starts_with_the_open_hand_held_still():
    _, m = demo("box_medium", "tripod", seed=3, open_hand_start=True)
    _, plain = demo("box_medium", "tripod", seed=3)
    assert plain.phases.t_start < 0.45
    hand = HumanHand(m.hand_scale)
    hold = m.t < OPEN_HOLD_S
    assert OPEN_HOLD_S >= 0.5 and m.phases.t_start > OPEN_HOLD_S + RELAX_S
    np.testing.assert_allclose(m.finger_joints[hold], np.broadcast_to(hand.open_posture(), m.finger_joints[hold].shape))
    np.testing.assert_allclose(m.hand_pose[m.t < m.phases.t_start], np.broadcast_to(m.hand_pose[0], (np.sum(m.t < m.phases.t_start), 4, 4)))
    spread = m.fingertips_hand[0, 1:, 1]
    assert np.all(np.diff(spread) < -0.02), "fingers spread apart"
    # the fingers relax before the reach and are still when it starts
    speed = np.linalg.norm(np.diff(m.fingertips_hand, axis=0), axis=2).max(axis=1) * m.rate_hz
    assert speed[(m.t[1:] > OPEN_HOLD_S) & (m.t[1:] < OPEN_HOLD_S + RELAX_S)].max() > 0.02
    assert speed[(m.t[1:] > OPEN_HOLD_S + RELAX_S) & (m.t[1:] <= m.phases.t_start)].max() < 1e-9


@pytest.mark.parametrize("object_id, grasp_type", [("box_medium", "tripod"), ("cylinder_medium", "heavy_power_wrap"),
                                                   ("sphere_medium", "spherical_precision")])
def test_a_viewpoint_turns_the_grasp_to_show_it_more_fingertips(object_id, grasp_type):
    """A viewpoint above the table on the far side from the start, like the robot's eyes across the
    table, sees more fingertips in the second half of the reach than with the grasp facing the start."""
    obj = get_object(object_id)
    pose, start = object_pose(obj), start_pose(x=-0.1, y=0.6)
    viewpoint = np.array([-0.17, -0.3, 0.6])
    plain = generate_demonstration(grasp_type, obj, pose, start, seed=5)
    viewed = generate_demonstration(grasp_type, obj, pose, start, seed=5, viewpoint=viewpoint)
    hand = HumanHand(1.0)

    def seen(m):
        """Fingertips in sight, summed over the second half of the reach."""
        p = m.phases
        frames = range(m.index_at(0.5 * (p.t_start + p.t_end)), m.index_at(p.t_end) + 1, 5)
        return sum(_tips_in_sight(hand, obj, np.linalg.inv(pose) @ m.hand_pose[i], m.finger_joints[i],
                                  viewpoint - pose[:3, 3]).sum() for i in frames)

    assert seen(viewed) > seen(plain)
    fingers, to_object = viewed.grasp_pose[:2, 2], pose[:2, 3] - start[:2, 3]
    cosine = np.dot(fingers, to_object) / np.linalg.norm(fingers) / np.linalg.norm(to_object)
    assert cosine >= np.cos(FACING_YAW_LIMIT + np.deg2rad(5.0))  # the hand placement may tilt it a little
    assert np.all(np.abs(tip_gaps(obj, viewed, viewed.index_at(viewed.phases.t_end))[viewed.involved]) < 0.0015)
    assert reach_penetration(obj, viewed) <= REACH_PENETRATION_LIMIT


def test_a_viewpoint_is_shown_the_closing_of_the_involved_fingers():
    """The turn favours the involved fingertips (INVOLVED_SIGHT_WEIGHT): a pinch on the medium
    cylinder, which a count of all five fingertips turned to show the idle three (thumb and index in
    sight in 8 % of the closing), shows its thumb and index in most of the closing."""
    obj = get_object("cylinder_medium")
    pose, start = object_pose(obj), start_pose(x=-0.1, y=0.6)
    viewpoint = np.array([-0.17, -0.3, 0.6])
    hand = HumanHand(1.0)
    shown = []
    for seed in range(4):
        m = generate_demonstration("pinch", obj, pose, start, seed=seed, viewpoint=viewpoint)
        closing = range(m.index_at(m.phases.t_pre), m.index_at(m.phases.t_end) + 1)
        seen = np.array([_tips_in_sight(hand, obj, np.linalg.inv(pose) @ m.hand_pose[i], m.finger_joints[i],
                                        viewpoint - pose[:3, 3]) for i in closing])
        shown.append(seen[:, m.involved].mean())
    assert np.mean(shown) >= 0.5


def test_speed_scales_the_duration():
    _, slow = demo("sphere_medium", "tripod", speed=0.7, seed=1)
    _, fast = demo("sphere_medium", "tripod", speed=1.4, seed=1)
    reach = lambda m: m.phases.t_end - m.phases.t_start
    assert reach(slow) == pytest.approx(2.0 * reach(fast), rel=1e-9)


def test_bad_arguments_are_value_errors():
    obj = get_object("sphere_medium")
    with pytest.raises(ValueError, match="viewpoint"):
        generate_demonstration("tripod", obj, object_pose(obj), start_pose(), viewpoint=np.array([np.nan, 0, 1]))
    with pytest.raises(ValueError, match="not annotated"):
        generate_demonstration("heavy_power_wrap", obj, object_pose(obj), start_pose())
    with pytest.raises(ValueError, match="rigid"):
        generate_demonstration("tripod", obj, 2 * object_pose(obj), start_pose())
    with pytest.raises(ValueError, match="4x4"):
        generate_demonstration("tripod", obj, np.eye(3), start_pose())
    with pytest.raises(ValueError, match="hand_scale"):
        generate_demonstration("tripod", obj, object_pose(obj), start_pose(), hand_scale=1.5)
    with pytest.raises(ValueError, match="speed"):
        generate_demonstration("tripod", obj, object_pose(obj), start_pose(), speed=0.0)


def test_minimum_jerk_profile():
    tau = np.linspace(0, 1, 101)
    s = minimum_jerk(tau)
    assert s[0] == 0 and s[-1] == 1 and s[50] == pytest.approx(0.5)
    assert np.all(np.diff(s) >= 0)


def test_sample_mocap_noise_and_gaps():
    _, m = demo("box_medium", "pinch", seed=1)
    clean = sample_mocap(m, rate_hz=100, noise_m=0.0, gap_prob=0.0, seed=0)
    np.testing.assert_allclose(clean.markers, m.markers[: len(clean.t)], atol=1e-12)
    noisy = sample_mocap(m, rate_hz=200, noise_m=0.0005, gap_prob=0.01, seed=4)
    assert noisy.markers.shape == (len(noisy.t), 8, 3)
    gaps = np.isnan(noisy.markers[..., 0])
    assert 0 < gaps.mean() < 0.5
    assert np.all(np.isnan(noisy.markers[gaps]))
    reference = sample_mocap(m, rate_hz=200, noise_m=0.0, gap_prob=0.0).markers
    residual = (noisy.markers - reference)[~gaps]
    assert np.std(residual) == pytest.approx(0.0005, rel=0.1)
    assert noisy.marker_names == m.marker_names


def test_sample_stereo_rate_and_noise():
    _, m = demo("box_medium", "pinch", seed=1)
    s = sample_stereo(m, rate_hz=25, noise_m=0.004, seed=2)
    assert np.allclose(np.diff(s.t), 0.04)
    assert s.fingertips.shape == (len(s.t), 5, 3) and s.hand_position.shape == (len(s.t), 3)
    truth = np.stack([np.interp(s.t, m.t, m.fingertips_world[:, 2, k]) for k in range(3)], axis=1)
    assert np.std(s.fingertips[:, 2] - truth) == pytest.approx(0.004, rel=0.2)
    with pytest.raises(ValueError):
        sample_stereo(m, noise_m=-1)
