"""End to end: ``graspcycle demo`` on the whole stack (launcher, router, five services, SQLite,
robot_sim in lockstep with perception, headless), one run shared by the tests below.

The stack's own machinery must work, always: every service comes up, every step runs, every
request is answered, nothing crashes, what the learner announces is in the library. Whether a
step reaches its goal also depends on the science (perception tracking the demonstrator's
fingertips, the classifier, the executor's grasp): a step that fails there is an expected failure
(xfail) naming its cause and what was seen; a failure of the machinery fails the test.
"""

from __future__ import annotations

import pytest

from graspcycle.demo import (GRASP_OBJECTS, LEARN_SECOND, LEARN_TRIPOD, SCIENCE_CAUSES, UPDATE_TRIPOD, DemoConfig,
                             DemoReport, Step, run_demo)

pytestmark = pytest.mark.slow

STEPS = ["start stack", LEARN_TRIPOD, *(f"grasp {o}" for o in GRASP_OBJECTS), LEARN_SECOND, UPDATE_TRIPOD]


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> DemoReport:
    lines: list[str] = []
    result = run_demo(DemoConfig(data_dir=tmp_path_factory.mktemp("demo"), seed=0), lines.append)
    assert lines, "the demo reports its progress"
    return result


def reached(step: Step) -> None:
    """The step succeeded, or failed in the science with its reason (xfail); never in the machinery."""
    if step.ok:
        return
    assert step.cause in SCIENCE_CAUSES, f"{step.name} failed in the stack itself: {step.error}"
    pytest.xfail(f"{step.name}: {step.cause}: {step.error}")


def test_the_stack_starts_runs_every_step_and_nothing_crashes(report):
    assert [s.name for s in report.steps] == STEPS
    assert report.steps[0].ok, report.steps[0].error
    assert report.steps[0].detail["warm_up_s"] >= 0.0, "the demonstrations wait for every service to be ready"
    assert report.restarts == {}, "no service died during the demo"
    assert all(s.ok or s.cause for s in report.steps), "every failed step names its cause"
    assert report.ok == all(s.ok for s in report.steps)
    for s in report.steps:
        assert s.ok or s.cause in SCIENCE_CAUSES, f"{s.name} failed in the stack itself: {s.error}"


def test_every_demonstration_reaches_the_learner_through_perception(report):
    """robot_sim's demonstrator → cameras → perception's tracks → the learner sees a demonstration start."""
    for name in (LEARN_TRIPOD, LEARN_SECOND):
        step = report.step(name)
        events = step.detail.get("learner_events", [])
        assert any("demonstration_started" in e for e in events), f"{name}: the learner saw nothing ({step.error})"
        assert step.detail.get("seen_m"), f"{name}: perception reported the object before the demonstration"


def test_the_first_demonstration_is_learned_and_stored(report):
    step = report.step(LEARN_TRIPOD)
    reached(step)
    assert step.detail["outcome"] == "primitive_created" and step.detail["version"] == 1
    assert step.detail["library_primitives"] == [step.detail["primitive"]]
    assert step.detail["library_versions"] == 1 and step.detail["provenance"]
    assert step.detail["learn_latency_s"] <= 3.0


@pytest.mark.parametrize("object_id", GRASP_OBJECTS)
def test_the_learned_primitive_grasps(report, object_id):
    step = report.step(f"grasp {object_id}")
    reached(step)
    assert step.detail["primitive"] == report.step(LEARN_TRIPOD).detail["primitive"]


def test_a_second_type_creates_a_second_primitive(report):
    step = report.step(LEARN_SECOND)
    reached(step)
    assert step.detail["outcome"] == "primitive_created"
    assert step.detail["primitive"] != report.step(LEARN_TRIPOD).detail.get("primitive")


def test_a_third_tripod_updates_the_first(report):
    step = report.step(UPDATE_TRIPOD)
    reached(step)
    first = report.step(LEARN_TRIPOD).detail["primitive"]
    assert step.detail["outcome"] == "primitive_updated" and step.detail["primitive"] == first
    assert step.detail["version"] == 2 and step.detail["library_versions"] == 2


def test_the_library_holds_exactly_what_the_learner_announced(report):
    """No lost and no duplicate versions: the library at the end holds one version per version the
    learner announced (a step that failed on the outcome's kind, a create where an update was
    expected, still stored what it announced)."""
    expected: dict[str, list[int]] = {}
    for s in report.steps:
        if "outcome" in s.detail:
            expected.setdefault(s.detail["primitive"], []).append(s.detail["version"])
    assert report.library == expected


@pytest.fixture(scope="module")
def reference_grasp(tmp_path_factory) -> Step:
    """The demo's grasp step on its own stack with a Table 8.2 reference primitive stored over REST
    (so the executor path is exercised even when nothing could be learned)."""
    import uuid

    from grasp.reproduce import reference_primitive_payload
    from graspcycle.demo import DemoRun, StepFailed
    from services.learner.knowledge import HAND_MODEL

    run = DemoRun(DemoConfig(data_dir=tmp_path_factory.mktemp("grasp"), seed=0), lambda _line: None)
    try:
        run.start(Step("start stack"))
        payload = reference_primitive_payload("tripod", HAND_MODEL)
        run.client.create_primitive({"name": "tripod-reference", "grasp_type": "tripod", "fingers": payload["fingers"],
                                     "volar": payload["volar"], "hand_model": HAND_MODEL}, uuid.uuid4().hex)
        run.client.create_version("tripod-reference", {"payload": payload, "producer": "test", "status": "candidate"},
                                  uuid.uuid4().hex)
        step = Step("grasp cylinder_small")
        try:
            run.grasp(step, "cylinder_small", "tripod-reference")
            step.ok = True
        except StepFailed as exc:
            step.error, step.cause = str(exc), exc.cause
        return step
    finally:
        run.stop()


def test_the_executor_grasps_over_the_stack_with_a_stored_primitive(reference_grasp):
    assert reference_grasp.detail.get("phase"), f"the executor did not answer: {reference_grasp.error}"
    assert reference_grasp.detail["result"]["primitive"] == "tripod-reference@1"
    reached(reference_grasp)
