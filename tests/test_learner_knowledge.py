"""The learner's knowledge: mean update of parameter sets, decisions, rebuild and sync from the library."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from grasp.objects import applicable_grasp_types
from grasp.taxonomy import TABLE_8_2_TYPES, reference_grasp, reference_parameters
from services.learner.knowledge import Knowledge, mean_parameter_sets, nearest_reference_type
from services.library.client import LibraryClient, LibraryRejected
from services.library.testing import LibraryServer


def test_mean_update_averages_numbers_and_keeps_the_grasp_type_information():
    stored = {"vsg": reference_parameters("tripod").to_dict(),
              "dmp": {"orientation": {"goal": [1.0, 0.0, 0.0, 0.0], "weights": [[1.0, 3.0]]}}}
    new = {"vsg": reference_parameters("pinch").to_dict(),
           "dmp": {"orientation": {"goal": [0.0, 1.0, 0.0, 0.0], "weights": [[3.0, 5.0]]}}}
    mean = mean_parameter_sets(stored, new)
    assert np.allclose(mean["vsg"]["stiffness"], 0.5 * (np.array(stored["vsg"]["stiffness"]) +
                                                         np.array(new["vsg"]["stiffness"])))
    assert mean["vsg"]["fingers_involved"] == stored["vsg"]["fingers_involved"]
    assert mean["vsg"]["grasp_type"] == "tripod" and mean["vsg"]["volar"] is False
    assert mean["vsg"]["t_end"] == pytest.approx(0.5 * (stored["vsg"]["t_end"] + new["vsg"]["t_end"]))
    assert mean["dmp"]["orientation"]["weights"] == [[2.0, 4.0]]
    assert np.linalg.norm(mean["dmp"]["orientation"]["goal"]) == pytest.approx(1.0)


def test_nearest_reference_type_recognises_every_reference_layout():
    for grasp_type in TABLE_8_2_TYPES:
        final = reference_grasp(grasp_type).final_configuration
        rotation = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))[0]
        assert nearest_reference_type(final @ rotation.T + 0.3) == grasp_type, "frame-free"


def test_the_nearest_type_compares_only_the_fingertips_seen_at_the_end():
    """Two fingertips lost during the closing are carried along with the hand at their open
    positions; compared too, they mistag most types; left out, every type is recognised."""
    right_with_all, right_with_seen = 0, 0
    for grasp_type in TABLE_8_2_TYPES:
        grasp = reference_grasp(grasp_type)
        for hidden in itertools.combinations(range(5), 2):
            final = grasp.final_configuration.copy()
            final[list(hidden)] = grasp.start[list(hidden)]
            observed = np.ones(5, bool)
            observed[list(hidden)] = False
            right_with_all += nearest_reference_type(final) == grasp_type
            right_with_seen += nearest_reference_type(final, observed=observed) == grasp_type
    cases = 10 * len(TABLE_8_2_TYPES)
    assert right_with_seen == cases
    assert right_with_all < 0.5 * cases
    knowledge = Knowledge()
    final = reference_grasp("tripod").final_configuration.copy()
    final[[1, 2]] = reference_grasp("tripod").start[[1, 2]]
    G = np.repeat(final[None], 16, axis=0)
    seen = np.array([True, False, False, True, True])
    assert knowledge.decide(G, None, "", observed=seen).grasp_type == "tripod"


def test_a_new_grasp_is_tagged_with_a_type_annotated_on_the_demonstrated_object():
    disc_grasp = reference_grasp("circular_power").final_configuration
    assert nearest_reference_type(disc_grasp) == "circular_power"
    on_cylinder = nearest_reference_type(disc_grasp, applicable_grasp_types("cylinder_medium"))
    assert on_cylinder in applicable_grasp_types("cylinder_medium")
    knowledge = Knowledge()
    G = np.repeat(disc_grasp[None], 16, axis=0)
    assert knowledge.decide(G, None, "cylinder_medium").grasp_type == on_cylinder
    assert knowledge.decide(G, None, "").grasp_type == "circular_power", "object unknown: every type"
    assert knowledge.decide(G, None, "no_such_object").grasp_type == "circular_power"
    with pytest.raises(ValueError):
        nearest_reference_type(disc_grasp, ())


def _payload(grasp_type: str, trajectory: np.ndarray) -> dict:
    vsg = reference_parameters(grasp_type).to_dict()
    return {"grasp_type": grasp_type, "fingers": [i for i, f in enumerate(vsg["fingers_involved"]) if f],
            "volar": vsg["volar"], "hand_model": "mmm_reference", "vsg": vsg, "dmp": {"position": {}},
            "classifier": {"trajectories": [trajectory.tolist()]}}


def _trajectory(grasp_type: str) -> np.ndarray:
    final = reference_grasp(grasp_type).final_configuration
    start = reference_grasp(grasp_type).start
    s = np.linspace(0.0, 1.0, 16)[:, None, None]
    return (start + s * (final - start)).reshape(16, 15)


def test_rebuild_and_sync_follow_the_library_and_labels_pick_the_primitive(tmp_path):
    with LibraryServer(tmp_path / "library") as library:
        client = LibraryClient(library.url, library.token)
        for name, grasp_type in (("my-tripod", "tripod"), ("my-pinch", "pinch")):
            payload = _payload(grasp_type, _trajectory(grasp_type))
            client.create_primitive({"name": name, "grasp_type": grasp_type, "fingers": payload["fingers"],
                                     "volar": payload["volar"], "hand_model": "mmm_reference"}, f"{name}-p")
            client.create_version(name, {"payload": payload, "producer": "test"}, f"{name}-v")
        knowledge = Knowledge()
        knowledge.rebuild(client)
        assert sorted(knowledge.primitives) == ["my-pinch", "my-tripod"]
        assert knowledge.classifier.n_demonstrations == 2
        labelled = knowledge.decide(_trajectory("tripod").reshape(16, 5, 3), {"grasp_type": "tripod"})
        assert (labelled.primitive, labelled.create) == ("my-tripod", False)
        fresh = knowledge.decide(_trajectory("tripod").reshape(16, 5, 3), {"grasp_type": "prismatic_wrap"})
        assert (fresh.primitive, fresh.create, fresh.volar) == ("prismatic-wrap", True, True)

        payload = _payload("circular_disk", _trajectory("circular_disk"))
        client.create_primitive({"name": "other", "grasp_type": "circular_disk", "fingers": payload["fingers"],
                                 "volar": False, "hand_model": "mmm_reference"}, "other-p")
        client.create_version("other", {"payload": payload, "producer": "someone-else"}, "other-v")
        assert knowledge.sync(client) == ["other"]
        assert knowledge.primitives["other"].version == 1 and knowledge.classifier.n_demonstrations == 3
        assert knowledge.sync(client) == []
        with pytest.raises(LibraryRejected) as rejected:
            client.create_version("nope", {"payload": payload, "producer": "test"}, "nope-v")
        assert rejected.value.status == 404
        client.close()
