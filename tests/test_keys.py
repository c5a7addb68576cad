"""Key expressions of DESIGN §4."""

import pytest

from proto import keys


def test_keys_follow_the_design_table():
    assert keys.clock() == "gc/armar3b/clock"
    assert keys.camera("left", "foveal") == "gc/armar3b/camera/left/foveal"
    assert keys.joints_state("r2") == "gc/r2/joints/state"
    assert keys.joints_command() == "gc/armar3b/joints/command"
    assert keys.ft("right") == "gc/armar3b/ft/right"
    assert keys.tactile("left") == "gc/armar3b/tactile/left"
    assert keys.imu() == "gc/armar3b/imu"
    assert keys.sim("reset") == "gc/armar3b/sim/reset"
    assert keys.gt("objects") == "gc/armar3b/gt/objects"
    assert keys.perception("fingertips") == "gc/armar3b/perception/fingertips"
    assert keys.learner_events() == "gc/armar3b/learner/events"
    assert keys.library_events() == "gc/library/events"
    assert keys.executor_grasp() == "gc/armar3b/executor/grasp"
    assert keys.executor_status() == "gc/armar3b/executor/status"
    assert keys.alive("learner") == "gc/armar3b/alive/learner"


@pytest.mark.parametrize(
    "call",
    [
        lambda: keys.clock("Bad Name"),
        lambda: keys.clock("a/b"),
        lambda: keys.camera("middle", "wide"),
        lambda: keys.camera("left", "tele"),
        lambda: keys.perception("feet"),
        lambda: keys.sim("explode"),
        lambda: keys.ft("up"),
    ],
)
def test_invalid_names_raise(call):
    with pytest.raises(ValueError):
        call()
