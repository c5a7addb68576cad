"""The learner's knowledge: mean update of parameter sets, decisions, rebuild and sync from the library."""

from __future__ import annotations

import numpy as np
import pytest

from grasp import objects
from grasp.grasptype import annotated_layout
from grasp.humanhand import REFERENCE_HAND_LENGTH, HumanHand
from grasp.objects import applicable_grasp_types
from grasp.taxonomy import reference_grasp, reference_parameters
from services.learner.knowledge import Knowledge, mean_parameter_sets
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


def test_a_new_grasp_s_type_compares_only_the_fingertips_seen_at_the_end():
    knowledge = Knowledge()
    final = reference_grasp("tripod").final_configuration.copy()
    final[[1, 2]] = reference_grasp("tripod").start[[1, 2]]
    G = np.repeat(final[None], 16, axis=0)
    seen = np.array([True, False, False, True, True])
    assert knowledge.decide(G, None, "", observed=seen).grasp_type == "tripod"


def test_a_new_grasp_is_tagged_with_a_type_annotated_on_the_demonstrated_object():
    """On a known object the layouts are that object's, on the demonstrator's hand: the tripod
    annotated on the medium cylinder, grasped by a hand 1.1 times the reference and normalised to
    the reference hand as the learner normalises it, is a tripod; an unknown object falls back to
    the reference layouts, among every type."""
    obj = objects.catalog()["cylinder_medium"]
    scale = 1.1
    tripod = annotated_layout(obj, "tripod", HumanHand(scale)) / scale
    knowledge = Knowledge()
    G = np.repeat(tripod[None], 16, axis=0)
    decision = knowledge.decide(G, None, "cylinder_medium", hand_length_m=scale * REFERENCE_HAND_LENGTH)
    assert decision.create and decision.grasp_type == "tripod"
    assert "cylinder_medium" in decision.reason
    disc_grasp = reference_grasp("circular_power").final_configuration
    D = np.repeat(disc_grasp[None], 16, axis=0)
    assert knowledge.decide(D, None, "cylinder_medium").grasp_type in applicable_grasp_types("cylinder_medium")
    assert knowledge.decide(D, None, "").grasp_type == "circular_power", "object unknown: every type"
    assert knowledge.decide(D, None, "no_such_object").grasp_type == "circular_power"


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


def test_a_model_of_another_type_than_the_seen_layout_does_not_take_the_demonstration():
    """A stored primitive tagged thumb-3-finger whose demonstration was, on the medium cylinder, a
    tripod: the same tripod again makes its model react, but with the fingertips seen at the end
    its layout there is a tripod's, so a new primitive is made; with only two seen, the classifier
    decides and the primitive is updated."""
    obj = objects.catalog()["cylinder_medium"]
    final = annotated_layout(obj, "tripod", HumanHand(1.0))
    start = reference_grasp("tripod").start
    s = np.linspace(0.0, 1.0, 16)[:, None, None]
    G = start + s * (final - start)
    knowledge = Knowledge()
    payload = _payload("thumb_3_finger", G.reshape(16, 15))
    knowledge.put("learned-001", "thumb_3_finger", payload["fingers"], False, payload, 1)
    assert knowledge.classifier.classify(G).primitive_id == "learned-001"
    checked = knowledge.decide(G, None, "cylinder_medium", observed=np.ones(5, bool))
    assert checked.create and checked.grasp_type == "tripod"
    assert "other types reacted (learned-001)" in checked.reason
    two_seen = knowledge.decide(G, None, "cylinder_medium", observed=np.array([1, 1, 0, 0, 0], bool))
    assert not two_seen.create and two_seen.primitive == "learned-001"
    unknown_object = knowledge.decide(G, None, "", observed=np.ones(5, bool))
    assert not unknown_object.create and unknown_object.primitive == "learned-001"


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
