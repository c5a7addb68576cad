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
