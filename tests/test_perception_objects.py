"""Objects by colour and the wrist marker, triangulated from robot_sim's rendered cameras."""

import numpy as np
import pytest

from bench.perception import raise_right_hand
from services.perception.marker import locate_markers
from services.perception.objects import locate_objects, priors_from_catalog, segment_objects
from services.robot_sim.model import base_pose
from services.robot_sim.simulator import SimConfig, Simulator


@pytest.fixture(scope="module")
def sim():
    s = Simulator(SimConfig(objects=("cylinder_medium",)))
    yield s
    s.close()


def views(sim):
    return {f"{f.eye}_{f.kind}": (f.image, f.K, f.T_base_cam) for f in sim.camera_set()}


@pytest.mark.parametrize("object_id", ["cylinder_medium", "sphere_small", "box_large", "disc_medium"])
def test_object_centre_and_identity_from_colour(sim, object_id):
    sim.reset()
    sim.spawn([object_id], sim.default_object_pose(object_id)[None])
    v = views(sim)
    found = locate_objects(v["left_wide"], v["right_wide"], priors_from_catalog())
    assert [o.object_id for o in found] == [object_id]
    truth = np.linalg.inv(base_pose(sim.data)) @ sim.object_pose(object_id)
    obj = found[0]
    assert obj.shape == sim.catalog[object_id].shape
    assert np.linalg.norm(obj.centre - truth[:3, 3]) < 0.003
    extent = 2 * sim.catalog[object_id].bounding_half_extents
    assert obj.size == pytest.approx(extent), "the catalog entry the colour names"


def test_objects_are_found_despite_camera_calibration_error():
    from services.robot_sim.injection import ErrorLevels

    errors = ErrorLevels(camera_translation_m=0.005, camera_rotation_rad=np.deg2rad(1.0), seed=2)
    erring = Simulator(SimConfig(objects=("cylinder_medium",), errors=errors))
    try:
        v = views(erring)
        found = locate_objects(v["left_wide"], v["right_wide"], priors_from_catalog())
        # The object is still reported (before, the 4 px epipolar bound dropped it); where it is
        # depends on the calibration: independent 1° errors per camera shift the depth by centimetres.
        assert [o.object_id for o in found] == ["cylinder_medium"]
        assert 0 < found[0].confidence <= 1
    finally:
        erring.close()


def test_no_object_no_detection(sim):
    sim.reset()
    sim.spawn([], np.zeros((0, 4, 4)))
    v = views(sim)
    assert locate_objects(v["left_wide"], v["right_wide"], priors_from_catalog()) == []
    assert segment_objects(np.zeros((480, 640, 3), np.uint8), priors_from_catalog()) == {}


def test_wrist_marker_is_triangulated_in_the_base_frame(sim):
    sim.reset()
    raise_right_hand(sim)
    markers = {m.side: m for m in locate_markers(views(sim))}
    assert "right" in markers
    truth = {h.side: h for h in sim.gt_robot_hands()}["right"].marker
    truth = (np.linalg.inv(base_pose(sim.data)) @ np.append(truth, 1.0))[:3]
    assert np.linalg.norm(markers["right"].position - truth) < 0.004


def test_the_wrist_a_marker_belongs_to_comes_from_the_kinematics_not_the_side_of_the_midline(sim):
    """A calibration error that puts the right wrist's ball left of the midline (as the head's did
    where a box's grasp brought the right hand to the middle of the table) makes the sign of x call
    it the left marker; the wrist the joint readings put nearest it is the right one."""
    from services.perception.marker import WristKinematics

    sim.reset()
    raise_right_hand(sim)
    truth = {h.side: h for h in sim.gt_robot_hands()}["right"].marker
    truth = (np.linalg.inv(base_pose(sim.data)) @ np.append(truth, 1.0))[:3]
    state = sim.joint_state()
    expected = WristKinematics().markers(dict(zip(state.names, state.position)))
    assert set(expected) == {"right", "left"}
    assert np.linalg.norm(expected["right"] - truth) < 0.01, "the readings' wrist, within the encoder noise"
    shift = np.eye(4)
    shift[0, 3] = -(truth[0] + 0.03)  # the whole view 3 cm past the midline
    shifted = {name: (image, K, shift @ T) for name, (image, K, T) in views(sim).items()}
    assert [m.side for m in locate_markers(shifted)] == ["left"], "by the sign of x"
    found = locate_markers(shifted, expected=expected)
    assert [m.side for m in found] == ["right"]
    assert found[0].position[0] == pytest.approx(-0.03, abs=0.004)
    assert WristKinematics().markers({"Shoulder_1_R": 0.1}) == {}, "no wrist without all its chain's readings"


def _remembered_cylinder(sim):
    """The medium cylinder at its default place, seen by both wide views and put into a fresh
    ObjectMemory: (priors, object id, the two views, the memory, what its first update found)."""
    from services.perception.objects import ObjectMemory, triangulate_objects

    priors = priors_from_catalog()
    object_id = "cylinder_medium"
    sim.reset()
    sim.spawn([object_id], sim.default_object_pose(object_id)[None])
    v = views(sim)
    whole = [(segment_objects(v[name][0], priors), v[name][1], v[name][2]) for name in ("left_wide", "right_wide")]
    memory = ObjectMemory()
    return priors, object_id, whole, memory, memory.update(triangulate_objects(*whole, priors), priors, whole)


def test_an_object_gone_from_both_views_is_forgotten_but_one_out_of_view_is_remembered(sim):
    priors, object_id, whole, memory, first = _remembered_cylinder(sim)
    assert [o.object_id for o in first] == [object_id]

    looking_away = []
    for _, K, T in whole:
        turned = T.copy()
        turned[:3, :3] = T[:3, :3] @ np.array([[-1.0, 0, 0], [0, 1, 0], [0, 0, -1]])  # half a turn about its y axis
        looking_away.append(({}, K, turned))
    for _ in range(2 * memory.forget_after_unseen):
        assert [o.object_id for o in memory.update([], priors, looking_away)] == [object_id], "out of view: remembered"

    empty = [({}, K, T) for _, K, T in whole]
    for _ in range(2 * memory.forget_after_unseen):
        assert [o.object_id for o in memory.update([], priors, empty, hand_in_view=True)] == [object_id], \
            "hidden by a human hand (enclosed in a grasp): remembered"
    for _ in range(memory.forget_after_unseen - 1):
        assert [o.object_id for o in memory.update([], priors, empty)] == [object_id], "hidden for a moment: remembered"
    assert memory.update([], priors, empty) == [], "in full view of both eyes and not seen: taken away, forgotten"


def test_an_object_seen_whole_where_another_is_remembered_displaces_the_memory(sim):
    from services.perception.objects import ObjectMemory, triangulate_objects

    priors = priors_from_catalog()

    def whole_views():
        v = views(sim)
        return [(segment_objects(v[name][0], priors), v[name][1], v[name][2]) for name in ("left_wide", "right_wide")]

    place = sim.default_object_pose("cylinder_large")
    sim.reset()
    sim.spawn(["cylinder_large"], place[None])
    memory = ObjectMemory()
    first = whole_views()
    assert [o.object_id for o in memory.update(triangulate_objects(*first, priors), priors, first)] == ["cylinder_large"]

    sim.reset()  # the large cylinder taken away, the medium one put on its spot
    sim.spawn(["cylinder_medium"], sim.default_object_pose("cylinder_medium")[None])
    now = whole_views()
    found = memory.update(triangulate_objects(*now, priors), priors, now, hand_in_view=True)
    assert [o.object_id for o in found] == ["cylinder_medium"], "a human hand in view does not keep the displaced one"
    assert "cylinder_large" not in memory.known


def test_a_partly_hidden_object_is_incomplete_and_the_memory_keeps_its_whole_estimate(sim):
    from services.perception.objects import ObjectMemory, triangulate_objects

    priors = priors_from_catalog()
    object_id = "cylinder_medium"

    def seen(hide_left_of_centre: bool):
        v = views(sim)
        out = []
        for name in ("left_wide", "right_wide"):
            image, K, T = v[name]
            image = image.copy()
            if hide_left_of_centre:  # a grey occluder over the object's left half
                sil = segment_objects(image, priors)[object_id]
                x, y, w, h = sil.bbox
                image[y:y + h, x:x + w // 2] = 110
            out.append((segment_objects(image, priors), K, T))
        return out

    sim.reset()
    sim.spawn([object_id], sim.default_object_pose(object_id)[None])
    truth = (np.linalg.inv(base_pose(sim.data)) @ sim.object_pose(object_id))[:3, 3]
    memory = ObjectMemory()
    whole = seen(False)
    found = memory.update(triangulate_objects(*whole, priors), priors, whole)
    assert found[0].complete and np.linalg.norm(found[0].centre - truth) < 0.003

    part = seen(True)
    partial = triangulate_objects(*part, priors)
    assert not partial[0].complete
    assert np.linalg.norm(partial[0].centre - truth) > 0.01, "half a silhouette misplaces the centroid"
    found = memory.update(partial, priors, part)
    assert [o.object_id for o in found] == [object_id] and not found[0].complete
    assert np.linalg.norm(found[0].centre - truth) < 0.003, "the remembered whole estimate"
    assert memory.update([], priors, [({}, K, T) for _, K, T in part]) == found, "out of view: remembered"

    moved = sim.default_object_pose(object_id)
    moved[:3, 3] += [0.12, 0.0, 0.0]
    sim.reset()
    sim.spawn([object_id], moved[None])
    part = seen(True)
    assert memory.update(triangulate_objects(*part, priors), priors, part) == [], "seen in part elsewhere: moved, forgotten"


def test_the_memory_outlasts_a_turned_head_calibration_and_a_whole_silhouette_beside_a_hand(sim):
    """The remembered centre is only as good as the camera poses it was triangulated with: views
    whose believed poses turned by 0.8° (the head's calibration error changes as it turns) still
    confirm it, partly seen; while a hand is in view, a whole silhouette the remembered object
    explains does not replace it; views showing the object farther than ``moved_m`` away do."""
    from dataclasses import replace

    from scipy.spatial.transform import Rotation

    from services.perception.objects import triangulate_objects

    priors, object_id, whole, memory, first = _remembered_cylinder(sim)
    remembered = first[0]

    def drifted(angle_deg: float) -> list:
        turn = np.eye(4)
        turn[:3, :3] = Rotation.from_rotvec([0.0, 0.0, np.radians(angle_deg)]).as_matrix()
        return [(seen, K, turn @ T) for seen, K, T in whole]

    small = drifted(0.8)
    partial = triangulate_objects(*small, priors)
    shift = np.linalg.norm(partial[0].centre - remembered.centre)
    assert 0.005 < shift < memory.moved_m, "the turned belief moves the triangulated object by millimetres"
    incomplete = [replace(partial[0], complete=False)]
    found = memory.update(incomplete, priors, small)
    assert [o.object_id for o in found] == [object_id] and np.allclose(found[0].centre, remembered.centre), \
        "seen in part through the turned belief: remembered, not taken for moved"
    found = memory.update(partial, priors, small, hand_in_view=True)
    assert np.allclose(found[0].centre, remembered.centre), "whole beside a hand, explained: the memory stays"
    found = memory.update(partial, priors, small)
    assert np.allclose(found[0].centre, partial[0].centre), "whole with no hand in view: the new estimate"

    far = drifted(6.0)
    assert memory.update([], priors, far, hand_in_view=True) == [], "seen well away from its place: moved, forgotten"


def test_a_whole_silhouette_far_from_every_hand_replaces_the_memory(sim):
    """The head's calibration error changes as it turns: a whole estimate seen while the hands in
    view are all farther than ``hand_reach_m`` from the object replaces the remembered one; one with
    a hand near it, or with the hands' places unknown, does not."""
    from scipy.spatial.transform import Rotation

    from services.perception.objects import triangulate_objects

    priors, object_id, whole, memory, first = _remembered_cylinder(sim)
    remembered = first[0]
    turn = np.eye(4)
    turn[:3, :3] = Rotation.from_rotvec([0.0, 0.0, np.radians(0.8)]).as_matrix()
    turned = [(seen, K, turn @ T) for seen, K, T in whole]
    estimate = triangulate_objects(*turned, priors)
    assert estimate[0].complete and np.linalg.norm(estimate[0].centre - remembered.centre) > 0.005

    near = remembered.centre + [0.0, -0.15, 0.1]
    far = remembered.centre + [0.0, -0.25, 0.2]
    for hands, what in ((None, "hands somewhere in view"), (np.array([far, near]), "a hand near the object")):
        found = memory.update(estimate, priors, turned, hand_in_view=True, hands=hands)
        assert np.allclose(found[0].centre, remembered.centre), f"{what}: the memory stays"
    found = memory.update(estimate, priors, turned, hand_in_view=True, hands=np.array([far]))
    assert np.allclose(found[0].centre, estimate[0].centre) and found[0].complete, \
        "every hand beyond reach: the estimate of the current views"


def test_without_a_human_hand_the_gaze_turns_to_the_robot_hand_and_the_object_it_reaches_for(sim):
    from services.perception.pipeline import MARKER_PULL_MAX_M, WORKSPACE_GAZE_AFTER_SETS, Perception

    object_id = "cylinder_medium"
    sim.reset()
    sim.spawn([object_id], sim.default_object_pose(object_id)[None])
    perception = Perception(priors_from_catalog(), seed=0)
    frames = {f"{f.eye}_{f.kind}": f for f in sim.camera_set()}
    targets = [perception.process(frames).gaze_target for _ in range(2 * WORKSPACE_GAZE_AFTER_SETS)]
    assert all(t is None for t in targets), "no hand and no robot hand: the head stays where it looks"
    centre = (np.linalg.inv(base_pose(sim.data)) @ sim.object_pose(object_id))[:3, 3]
    grasping = perception.process(frames, robot_grasping=True).gaze_target
    assert np.linalg.norm(grasping - centre) < 0.005, "the robot grasps, its hand not yet in view: the objects"
    state = sim.joint_state()
    readings = dict(zip(state.names, state.position))
    towards = perception.process(frames, robot_grasping=True, joints=readings)
    assert not [m for m in towards.markers if not m.lost], "the hand still out of view"
    kinematic = perception.wrist_markers
    nearest = min(kinematic.values(), key=lambda p: np.linalg.norm(p - centre))
    pull = towards.gaze_target - perception.object_memory.known[object_id].centre
    assert np.linalg.norm(pull) == pytest.approx(min(MARKER_PULL_MAX_M, 0.5 * np.linalg.norm(nearest - centre)), abs=0.005)
    assert np.dot(pull, nearest - centre) > 0, "out of view, the hand is where the joint readings put it"

    raise_right_hand(sim)
    frames = {f"{f.eye}_{f.kind}": f for f in sim.camera_set()}
    assert perception.process(frames).gaze_target is None, "the robot's hand in view, no grasp running: the head stays"
    result = perception.process(frames, robot_grasping=True)
    marker = {m.side: m for m in result.markers}["right"].position
    remembered = perception.object_memory.known[object_id].centre
    pull = result.gaze_target - remembered
    assert np.linalg.norm(pull) == pytest.approx(min(MARKER_PULL_MAX_M, 0.5 * np.linalg.norm(marker - remembered)))
    assert np.dot(pull, marker - remembered) > 0, "moved from the object towards the robot's hand"


def test_the_workspace_gaze_holds_still_once_the_robot_hand_nears_the_object(sim):
    """The head's calibration error changes as it turns, and the object is remembered from the views
    before the hand hides it: from the moment the wrist marker comes within ``GAZE_HOLD_M`` of the
    object to the end of the grasp the gaze target holds."""
    from proto import MarkerTrack
    from services.perception.pipeline import GAZE_HOLD_M, Perception

    object_id = "cylinder_medium"
    sim.reset()
    sim.spawn([object_id], sim.default_object_pose(object_id)[None])
    perception = Perception(priors_from_catalog(), seed=0)
    perception.process({f"{f.eye}_{f.kind}": f for f in sim.camera_set()})
    centre = perception.object_memory.known[object_id].centre

    def target(offset, grasping: bool = True):
        marker = MarkerTrack(side="right", position=centre + np.asarray(offset), confidence=1.0, lost=False)
        return perception._workspace_target([marker], grasping)

    far = target([0.0, -0.5, 0.2])
    assert np.linalg.norm(far - target([0.1, -0.5, 0.2])) > 0.01, "the hand far: the gaze follows it"
    near = target([0.0, -GAZE_HOLD_M + 0.05, 0.1])
    for offset in ([0.0, -0.15, 0.05], [0.05, -0.05, 0.0]):
        assert np.allclose(target(offset), near), "the hand near the object: the target holds"
    assert target([0.0, -0.15, 0.05], grasping=False) is None
    assert np.allclose(target([0.0, -0.5, 0.2]), far), "a new grasp: the gaze follows the hand again"

    perception.marker_positions = [centre + [0.0, -0.15, 0.1]]
    assert perception._marker_near_object(), "the marker near the object: no more vergence findings from it"
    perception.marker_positions = [centre + [0.0, -0.3, 0.2]]
    assert not perception._marker_near_object()
