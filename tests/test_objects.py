"""The object catalog: loading, validation, scaling rule, surfaces, annotated grasps."""

import colorsys
import copy

import numpy as np
import pytest

from grasp.humanhand import HumanHand
from grasp.synth import palm_gap
from grasp.objects import (
    GRASP_TYPES, SHAPES, SIZE_SCALES, TABLE_RGB, WRIST_MARKER_RGB, applicable_grasp_types, catalog,
    get_object, load_catalog_data, parse_catalog, ray_intersection, signed_distance, surface_normal,
)

SKIN_RGB = (0.87, 0.67, 0.55)


def test_catalog_has_every_shape_at_every_size():
    models = catalog()
    expected = {f"{shape}_{size}" for shape in SHAPES for size in SIZE_SCALES}
    assert set(models) == expected
    for m in models.values():
        assert m.scale == SIZE_SCALES[m.size]
        reference = models[f"{m.shape}_medium"]
        np.testing.assert_allclose(m.bounding_half_extents, reference.bounding_half_extents * m.scale)
        assert m.mass == pytest.approx(reference.mass * m.scale ** 3)


def test_reference_sizes_fit_a_human_and_the_armar_hand():
    models = catalog()
    assert 0.03 <= models["cylinder_medium"].dimensions["radius"] <= 0.04
    assert models["sphere_medium"].dimensions["radius"] == pytest.approx(0.04)
    assert models["disc_medium"].dimensions["radius"] == pytest.approx(0.05)
    assert models["disc_medium"].dimensions["thickness"] == pytest.approx(0.025)
    np.testing.assert_allclose(models["box_medium"].dimensions["half_extents"], [0.03, 0.03, 0.05])
    for m in models.values():
        assert 0.01 < m.mass < 1.0


def _hue_saturation(rgb):
    h, s, _ = colorsys.rgb_to_hsv(*rgb)
    return h * 360.0, s


def test_colours_are_distinct_saturated_and_clear_of_skin_red_and_table():
    rgbs = [m.rgb for m in catalog().values()]
    hues = []
    for rgb in rgbs:
        hue, saturation = _hue_saturation(rgb)
        assert saturation > 0.7
        hues.append(hue)
        for avoid in (SKIN_RGB, WRIST_MARKER_RGB):
            avoid_hue, _ = _hue_saturation(avoid)
            assert min(abs(hue - avoid_hue), 360 - abs(hue - avoid_hue)) > 35
        assert np.linalg.norm(np.subtract(rgb, TABLE_RGB)) > 0.5
    hues = np.sort(hues)
    assert np.min(np.diff(np.append(hues, hues[0] + 360))) >= 20


def test_every_canonical_grasp_type_is_annotated_somewhere():
    covered = {t for m in catalog().values() for t in m.grasp_types}
    assert covered == set(GRASP_TYPES)
    assert applicable_grasp_types("cylinder_medium") == tuple(
        t for t in GRASP_TYPES if t in get_object("cylinder_medium").grasps)
    assert "tripod" in applicable_grasp_types("cylinder_small")
    assert "circular_disk" not in applicable_grasp_types("sphere_large")
    with pytest.raises(ValueError):
        applicable_grasp_types("teapot_medium")


@pytest.mark.parametrize("object_id", sorted(catalog()))
def test_annotations_are_physically_consistent(object_id):
    obj = get_object(object_id)
    hand = HumanHand()
    for grasp_type, g in obj.grasps.items():
        rot = g.hand_pose[:3, :3]
        np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-9)
        assert np.linalg.det(rot) == pytest.approx(1.0)
        # involved contacts on the (scaled) surface, rest fingertips clear of it
        assert np.all(np.abs(obj.signed_distance(g.contacts[g.involved])) < 1e-3), grasp_type
        assert np.all(obj.signed_distance(g.contacts[~g.involved]) > 0.005), grasp_type
        assert g.involved[0] and g.involved[1], "every grasp type uses thumb and index"
        # palm on the object exactly for volar grasps
        gap = palm_gap(hand, obj, g.hand_pose)
        if g.volar:
            assert abs(gap) < 2.5e-3, grasp_type
        else:
            assert gap > 0.004, grasp_type
        # a right hand reaching over a table from the demonstrator's side (-x): forearm points
        # back towards -x, the palm centre is above the table
        forearm = -rot[:, 2]
        assert forearm[0] < -0.3, grasp_type
        assert g.hand_pose[2, 3] > -obj.rest_height + 0.01


def test_grasp_types_use_the_right_digits():
    fingers = {
        "pinch": [True, True, False, False, False],
        "tripod": [True, True, True, False, False],
        "thumb_3_finger": [True, True, True, True, False],
        "thumb_4_finger": [True] * 5,
        "spherical_power": [True] * 5,
        "heavy_power_wrap": [True] * 5,
    }
    volar = {"spherical_power", "circular_power", "heavy_power_wrap", "medium_precision_wrap",
             "adducted_wrap", "prismatic_wrap"}
    for m in catalog().values():
        for t, g in m.grasps.items():
            if t in fingers:
                assert g.involved.tolist() == fingers[t], (m.object_id, t)
            assert g.volar == (t in volar), (m.object_id, t)


def test_scaling_follows_eq_7_9():
    medium, large = get_object("sphere_medium"), get_object("sphere_large")
    g1, g2 = medium.grasps["spherical_precision"], large.grasps["spherical_precision"]
    np.testing.assert_allclose(g2.contacts[g2.involved], 1.25 * g1.contacts[g1.involved])
    np.testing.assert_allclose(g2.hand_pose[:3, :3], g1.hand_pose[:3, :3])


def test_signed_distance_normals_and_rays():
    sphere = {"radius": 0.04}
    assert signed_distance("sphere", sphere, [0.1, 0, 0]) == pytest.approx(0.06)
    assert signed_distance("sphere", sphere, [0, 0, 0]) == pytest.approx(-0.04)
    box = {"half_extents": np.array([0.03, 0.03, 0.05])}
    assert signed_distance("box", box, [0.05, 0, 0]) == pytest.approx(0.02)
    assert signed_distance("box", box, [0.04, 0.04, 0]) == pytest.approx(np.hypot(0.01, 0.01))
    cylinder = {"radius": 0.035, "height": 0.12}
    assert signed_distance("cylinder", cylinder, [0, 0, 0.08]) == pytest.approx(0.02)
    assert signed_distance("disc", {"radius": 0.05, "thickness": 0.02}, [0.0, 0.0, 0.0]) == pytest.approx(-0.01)
    np.testing.assert_allclose(surface_normal("cylinder", cylinder, [0.05, 0, 0]), [1, 0, 0], atol=1e-6)
    np.testing.assert_allclose(surface_normal("box", box, [0, 0, 0.07]), [0, 0, 1], atol=1e-6)
    hit = ray_intersection("sphere", sphere, np.array([[-0.2, 0, 0], [-0.2, 0.1, 0]]), np.array([1.0, 0, 0]))
    assert hit[0] == pytest.approx(0.16, abs=1e-6)
    assert np.isinf(hit[1])
    assert ray_intersection("box", box, [0, 0, 0.2], [0, 0, -1]) == pytest.approx(0.15, abs=1e-6)
    with pytest.raises(ValueError):
        signed_distance("torus", {}, [0, 0, 0])


def _mutated(mutate):
    data = copy.deepcopy(load_catalog_data())
    mutate(data)
    return data


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d.pop("version"), "version"),
    (lambda d: d["shapes"].pop("disc"), "disc"),
    (lambda d: d["shapes"]["box"]["dimensions"].update(half_extents=[0.03, -0.03, 0.05]), "positive"),
    (lambda d: d["shapes"]["sphere"]["dimensions"].update(radius="big"), "positive number"),
    (lambda d: d["shapes"]["sphere"].update(mass=-1), "positive number"),
    (lambda d: d["shapes"]["sphere"]["grasps"].update(hook=d["shapes"]["sphere"]["grasps"]["tripod"]), "unknown grasp type"),
    (lambda d: d["shapes"]["sphere"]["grasps"]["tripod"]["hand_pose"].update(quat_wxyz=[1, 1, 0, 0]), "unit length"),
    (lambda d: d["shapes"]["sphere"]["grasps"]["tripod"]["contacts"][0].__setitem__(0, 0.5), "off the surface"),
    (lambda d: d["shapes"]["sphere"]["grasps"]["tripod"].update(involved=[True, True]), "five booleans"),
    (lambda d: d["shapes"]["sphere"]["grasps"]["tripod"].pop("volar"), "missing keys"),
    (lambda d: d["shapes"]["sphere"]["rgb"].update(small=d["shapes"]["sphere"]["rgb"]["medium"]), "same colour"),
    (lambda d: d["shapes"]["cylinder"]["rgb"].update(large=[0.5, 2.0, 0.1]), "colour"),
])
def test_bad_catalog_data_is_a_clear_value_error(mutate, message):
    with pytest.raises(ValueError, match=message):
        parse_catalog(_mutated(mutate))


def test_catalog_returns_a_fresh_mapping():
    first = catalog()
    first.clear()
    assert len(catalog()) == 12
