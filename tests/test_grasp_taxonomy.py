"""Cutkosky taxonomy and the Table 8.2 reference parameter sets."""

import numpy as np
import pytest

from grasp import taxonomy as tx
from grasp.vsg import PARAMETER_NAMES


def test_all_sixteen_cutkosky_types_with_unique_numbers():
    assert len(tx.GRASP_TYPES) == 16
    assert sorted(g.cutkosky_number for g in tx.GRASP_TYPES.values()) == list(range(1, 17))


def test_table_8_2_types_have_parameter_sets_in_the_documented_reading():
    assert len(tx.TABLE_8_2_TYPES) == 12
    for type_id in tx.TABLE_8_2_TYPES:
        k = tx.reference_stiffness(type_id)
        assert k.shape == (len(PARAMETER_NAMES),) and np.all(k > 0)
    # tripod row: 17.21 28.04 18.93 2.08 (1.00, 1.00, 11.08, 16.23, 1.00, 1.00, 1.00)
    k = dict(zip(PARAMETER_NAMES, tx.reference_stiffness("tripod")))
    assert (k["kc1"], k["ks1"], k["kcvf"], k["ksvf"]) == (17.21, 28.04, 18.93, 2.08)
    assert (k["k14"], k["k15"]) == (11.08, 16.23)


def test_classes_and_fingers():
    assert tx.grasp_type("pinch").fingers_involved == (True, True, False, False, False)
    assert tx.grasp_type("tripod").fingers_involved == (True, True, True, False, False)
    assert tx.grasp_type("prismatic_wrap").volar and tx.grasp_type("prismatic_wrap").power
    assert tx.grasp_type("spherical_precision").precision
    assert not tx.grasp_type("lateral_pinch").volar


def test_unknown_type_raises_value_error():
    with pytest.raises(ValueError, match="unknown grasp type"):
        tx.grasp_type("power_claw")
    with pytest.raises(ValueError, match="no Table 8.2"):
        tx.reference_stiffness("platform")


@pytest.mark.parametrize("type_id", tx.TABLE_8_2_TYPES)
def test_reference_grasps_lie_on_their_objects_and_within_reach(type_id):
    ref = tx.reference_grasp(type_id)
    p = tx.reference_parameters(type_id)
    d = np.linalg.norm(ref.final_configuration, axis=1)
    assert np.all(d > p.stabilisation_min) and np.all(d < p.stabilisation_max)
    inv = np.array(tx.grasp_type(type_id).fingers_involved)
    dist = np.linalg.norm(ref.final_configuration[inv] - ref.object_centre, axis=1)
    if ref.shape == "sphere":
        assert np.allclose(dist, ref.diameter / 2)
    assert np.all(dist >= ref.diameter / 2 - 1e-12)
