"""The type of a new grasp from its final fingertip layout (grasp.grasptype)."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

from bench.demos import synthetic_demo
from grasp import objects
from grasp.grasptype import (annotated_layout, layout_distances, nearest_grasp_type, object_layouts,
                             reference_layouts)
from grasp.humanhand import REFERENCE_HAND_LENGTH, HumanHand
from grasp.learn import demonstrated_hand_length, prepare_demonstration
from grasp.taxonomy import TABLE_8_2_TYPES, reference_grasp


def _turned(configuration: np.ndarray, seed: int) -> np.ndarray:
    rotation = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))[0]
    return configuration @ rotation.T + 0.3


def test_every_reference_layout_is_recognised_in_any_frame():
    layouts = reference_layouts()
    for grasp_type in TABLE_8_2_TYPES:
        assert nearest_grasp_type(_turned(layouts[grasp_type], 1), layouts) == grasp_type


def test_every_annotated_layout_is_recognised_on_its_object_for_every_hand_size():
    for obj in objects.catalog().values():
        for scale in (0.85, 1.0, 1.15):
            layouts = object_layouts(obj, HumanHand(scale))
            assert set(layouts) == set(obj.grasp_types)
            for grasp_type, layout in layouts.items():
                assert nearest_grasp_type(_turned(layout, 2), layouts) == grasp_type, (obj.object_id, scale)


def test_annotated_fingertips_lie_one_tip_radius_off_the_object_and_rest_with_the_hand():
    obj = objects.catalog()["cylinder_medium"]
    annotation = obj.grasps["tripod"]
    for scale in (0.85, 1.15):
        hand = HumanHand(scale)
        tips = annotated_layout(obj, "tripod", hand)
        involved = annotation.involved
        assert obj.signed_distance(tips[involved]) == pytest.approx(hand.tip_radii[involved], abs=1e-6)
        rest = annotation.rest_positions_hand[~involved] * scale
        to_hand = np.linalg.inv(annotation.hand_pose)
        assert tips[~involved] @ to_hand[:3, :3].T + to_hand[:3, 3] == pytest.approx(rest)


def test_only_the_fingertips_seen_at_the_end_are_compared():
    """Two fingertips lost during the closing are carried along with the hand at their open
    positions; compared too, they mistag most types; left out, every type is recognised."""
    layouts = reference_layouts()
    right_with_all, right_with_seen = 0, 0
    for grasp_type in TABLE_8_2_TYPES:
        grasp = reference_grasp(grasp_type)
        for hidden in itertools.combinations(range(5), 2):
            final = grasp.final_configuration.copy()
            final[list(hidden)] = grasp.start[list(hidden)]
            observed = np.ones(5, bool)
            observed[list(hidden)] = False
            right_with_all += nearest_grasp_type(final, layouts) == grasp_type
            right_with_seen += nearest_grasp_type(final, layouts, observed) == grasp_type
    cases = 10 * len(TABLE_8_2_TYPES)
    assert right_with_seen == cases
    assert right_with_all < 0.5 * cases
    with pytest.raises(ValueError):
        nearest_grasp_type(layouts["tripod"], {})


def test_the_object_s_own_layouts_tag_stereo_demonstrations_far_better_than_the_reference_ones():
    """Stereo-like demonstrations (4 mm noise) of four types on random objects and hand sizes,
    prepared as the learner prepares them (hand length estimated, normalised to the reference
    hand): the object's layouts on the estimated hand tag nearly all of them, the reference
    layouts (the reference object's size, not this one's) far fewer."""
    own, reference, n = 0, 0, 0
    for grasp_type in ("tripod", "heavy_power_wrap", "pinch", "adducted_wrap"):
        for seed in range(3):
            sample = synthetic_demo(grasp_type, 7100 + seed, "stereo")
            length = demonstrated_hand_length(sample.demo)
            final = prepare_demonstration(replace(sample.demo, hand_length_m=length)).fingertips[-1]
            scale = length / REFERENCE_HAND_LENGTH
            layouts = object_layouts(objects.catalog()[sample.motion.object_id], HumanHand(scale))
            own += nearest_grasp_type(final * scale, layouts) == grasp_type
            reference += nearest_grasp_type(final, reference_layouts()) == grasp_type
            n += 1
    assert own >= 0.9 * n
    assert reference <= 0.5 * n


def test_layout_distances_are_the_ten_fingertip_pairs():
    configuration = np.zeros((5, 3))
    configuration[:, 0] = [0.0, 0.01, 0.03, 0.06, 0.10]
    d = layout_distances(configuration)
    assert d.shape == (10,)
    assert d[0] == pytest.approx(0.01) and d[3] == pytest.approx(0.10) and d[-1] == pytest.approx(0.04)
