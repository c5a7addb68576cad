"""The kinematic human reference hand: forward/inverse kinematics, markers, MJCF description."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from grasp.humanhand import (
    FINGERTIP_MARKER_INDEX, JOINT_NAMES, MARKER_NAMES, N_JOINTS, REFERENCE_HAND_LENGTH, HumanHand,
)


def random_postures(hand: HumanHand, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = rng.uniform(hand.joint_limits[:, 0], hand.joint_limits[:, 1], (n, N_JOINTS))
    return hand.couple(q)


@pytest.mark.parametrize("scale", [0.85, 1.0, 1.15])
def test_hand_length_is_wrist_to_straight_middle_tip(scale):
    hand = HumanHand(scale)
    tips = hand.fingertips(np.zeros(N_JOINTS))
    middle_tip_surface = tips[2, 2] + hand.tip_radii[2]
    assert middle_tip_surface - hand.wrist_position[2] == pytest.approx(REFERENCE_HAND_LENGTH * scale, abs=1e-9)
    assert hand.length == pytest.approx(REFERENCE_HAND_LENGTH * scale)


def test_flat_hand_layout_matches_the_documented_frame():
    tips = HumanHand().fingertips(np.zeros(N_JOINTS))
    # fingers point distally (+z), ordered from the radial (thumb, +y) to the ulnar side
    assert np.all(tips[1:, 2] > 0.09)
    assert np.all(np.diff(tips[1:, 1]) < 0)
    assert tips[0, 1] > tips[1, 1]
    # flexion moves fingertips to the volar side (+x)
    q = np.zeros(N_JOINTS)
    q[[5, 6]] = 0.8
    assert HumanHand().fingertips(HumanHand().couple(q))[1, 0] > 0.05


@pytest.mark.parametrize("scale", [0.85, 1.0, 1.15])
def test_fk_ik_round_trip_within_a_millimetre(scale):
    hand = HumanHand(scale)
    q = random_postures(hand, 3000, seed=int(scale * 100))
    targets = hand.fingertips(q)
    q_ik, error = hand.inverse(targets)
    reached = hand.fingertips(q_ik)
    assert np.max(np.linalg.norm(reached - targets, axis=-1)) < 1e-3
    assert np.max(error) < 1e-3
    assert hand.within_limits(q_ik)


def test_ik_of_unreachable_targets_stays_within_limits_and_reports_the_error():
    hand = HumanHand()
    rng = np.random.default_rng(3)
    targets = rng.uniform(-0.3, 0.3, (500, 5, 3))
    q, error = hand.inverse(targets)
    assert hand.within_limits(q)
    np.testing.assert_allclose(error, np.linalg.norm(hand.fingertips(q) - targets, axis=-1), atol=1e-12)
    assert np.median(error) > 0.05


def test_forward_is_vectorised_over_leading_axes():
    hand = HumanHand(1.1)
    q = random_postures(hand, 12, seed=5).reshape(3, 4, N_JOINTS)
    kin = hand.forward(q)
    assert kin.fingertips.shape == (3, 4, 5, 3)
    assert kin.segment_frames.shape == (3, 4, 5, 3, 4, 4)
    single = hand.forward(q[2, 1])
    np.testing.assert_allclose(kin.fingertips[2, 1], single.fingertips)
    rot = kin.segment_frames[..., :3, :3]
    np.testing.assert_allclose(np.swapaxes(rot, -1, -2) @ rot, np.broadcast_to(np.eye(3), rot.shape), atol=1e-12)


def test_markers_follow_eq_5_23_hand_frame():
    hand = HumanHand()
    m = dict(zip(MARKER_NAMES, hand.markers(np.zeros(N_JOINTS))))
    assert len(MARKER_NAMES) == 8 and len(set(MARKER_NAMES)) == 8
    assert m["RPM"][0] < -hand.palm_half_thickness        # back of the hand
    assert m["RPTS"][1] > 0.04 and m["RPPS"][1] < -0.04     # thumb side / pinkie side
    z = (m["RPM"] - m["RMI"]) / np.linalg.norm(m["RPM"] - m["RMI"])
    y = np.cross(z, m["RPPS"] - m["RPTS"])
    y /= np.linalg.norm(y)
    x = np.cross(z, y)
    # Eq 5.23 axes are (y, -x, -z) of our right-handed hand frame for a flat hand
    assert np.dot(x, [0, 1, 0]) > 0.98
    assert np.dot(y, [-1, 0, 0]) > 0.98
    assert np.dot(z, [0, 0, -1]) > 0.98


def test_fingertip_markers_sit_on_the_nails():
    hand = HumanHand()
    q = random_postures(hand, 50, seed=9)
    markers = hand.markers(q)[:, FINGERTIP_MARKER_INDEX:]
    tips = hand.fingertips(q)
    distance = np.linalg.norm(markers - tips, axis=-1)
    np.testing.assert_allclose(distance, np.broadcast_to(hand.tip_radii + 0.004, distance.shape), atol=1e-9)


def _tree_fingertips(hand: HumanHand, q: np.ndarray) -> dict[str, np.ndarray]:
    """Compose the segment tree as an MJCF loader would and return body origins in the hand frame."""
    world: dict[str, np.ndarray] = {}
    for seg in hand.segment_tree():
        local = np.eye(4)
        w, x, y, z = seg.quat
        local[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix()
        local[:3, 3] = seg.pos
        if seg.joint_name is not None:
            angle = q[JOINT_NAMES.index(seg.joint_name)]
            joint = np.eye(4)
            joint[:3, :3] = Rotation.from_rotvec(angle * seg.joint_axis).as_matrix()
            local = local @ joint
        parent = np.eye(4) if seg.parent is None else world[seg.parent]
        world[seg.name] = parent @ local
    forearm_in_hand = np.linalg.inv(world["hand"])
    return {name: forearm_in_hand @ t for name, t in world.items()}


def test_segment_tree_reproduces_forward_kinematics():
    hand = HumanHand(0.9)
    tree = hand.segment_tree()
    names = [s.name for s in tree]
    assert len(names) == len(set(names)) == 2 + 5 * 5
    assert {s.joint_name for s in tree if s.joint_name} == set(JOINT_NAMES)
    for seg in tree:
        assert seg.parent is None or names.index(seg.parent) < names.index(seg.name)
    for q in random_postures(hand, 5, seed=1):
        bodies = _tree_fingertips(hand, q)
        tips = hand.fingertips(q)
        for i, digit in enumerate(("thumb", "index", "middle", "ring", "pinkie")):
            np.testing.assert_allclose(bodies[f"{digit}_tip"][:3, 3], tips[i], atol=1e-9)
    forearm = hand.forearm_pose(np.eye(4))
    np.testing.assert_allclose(forearm[:3, 3], hand.wrist_position)


def test_bad_input_is_rejected():
    with pytest.raises(ValueError):
        HumanHand(0.1)
    with pytest.raises(ValueError):
        HumanHand(float("nan"))
    with pytest.raises(ValueError):
        HumanHand().forward(np.zeros(19))
    with pytest.raises(ValueError):
        HumanHand().inverse(np.zeros((4, 3)))
