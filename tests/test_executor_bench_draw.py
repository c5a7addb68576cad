"""The executor benchmark's trial draw covers every type annotated on all sizes of a shape."""

import numpy as np

from bench.executor import trial_draw
from grasp import objects as catalog


def test_every_shape_type_pair_is_drawn_on_the_small_medium_and_large_object():
    draw = trial_draw(np.random.default_rng(3))
    assert len(draw) == len(set(draw)) >= 50
    for object_id, grasp_type in draw:
        assert grasp_type in catalog.applicable_grasp_types(object_id)
    for k in range(0, len(draw), 3):
        triple = [catalog.get_object(o) for o, _ in draw[k:k + 3]]
        assert [o.size for o in triple] == ["small", "medium", "large"]
        assert len({o.shape for o in triple}) == 1 and len({t for _, t in draw[k:k + 3]}) == 1
    sizes_per_type: dict[str, set[str]] = {}
    for object_id, grasp_type in draw:
        sizes_per_type.setdefault(grasp_type, set()).add(catalog.get_object(object_id).size)
    assert len(sizes_per_type) == 12, "all twelve Table 8.2 types"
    assert all(sizes == {"small", "medium", "large"} for sizes in sizes_per_type.values())


def test_the_order_follows_the_seed():
    assert trial_draw(np.random.default_rng(0)) == trial_draw(np.random.default_rng(0))
    assert trial_draw(np.random.default_rng(0)) != trial_draw(np.random.default_rng(1))
