"""Active gaze on robot_sim's head: the foveal views turn to a target smoothly, within limits, without oscillation."""

import numpy as np
import pytest

from proto import FingertipTrack, HandTrack, JointCommand
from services.perception.gaze import DEFAULT_LIMITS, GAZE_JOINTS, GazeController
from services.perception.pipeline import Perception
from services.robot_sim.simulator import SimConfig, Simulator


@pytest.fixture(scope="module")
def sim():
    s = Simulator(SimConfig(objects=("cylinder_medium",)))
    yield s
    s.close()


def angles(target, K, T):
    p = (target - T[:3, 3]) @ T[:3, :3]
    return np.arctan2(p[0], p[2]), np.arctan2(-p[1], p[2])


@pytest.mark.parametrize("target", [[0.10, 0.95, 1.10], [-0.15, 0.80, 1.00], [0.25, 0.70, 0.95]])
def test_foveal_views_converge_on_a_target(sim, target):
    target = np.array(target)
    sim.reset()
    state = sim.joint_state()
    gaze = GazeController()
    gaze.reset(dict(zip(state.names, state.position)))
    history, previous = [], dict(gaze.targets)
    for _ in range(75):  # three seconds of camera sets
        poses = sim.believed_camera_poses()
        cams = {eye: (sim.intrinsics(f"{eye}_foveal"), poses[f"{eye}_foveal"]) for eye in ("left", "right")}
        history.append([angles(target, *cams[eye]) for eye in ("left", "right")])
        targets = gaze.update(target, cams, 1 / 25)
        for name in GAZE_JOINTS:
            lo, hi = DEFAULT_LIMITS[name]
            assert lo - 1e-9 <= targets[name] <= hi + 1e-9
            assert abs(targets[name] - previous[name]) <= gaze.max_rate_rad_s / 25 + 1e-9
        previous = dict(targets)
        sim.command(JointCommand(stamp_ns=sim.stamp_ns, source="perception", names=list(GAZE_JOINTS),
                                 position=np.array([targets[n] for n in GAZE_JOINTS])))
        sim.step(sim.ticks_per_camera_set)
    history = np.degrees(np.array(history))  # (sets, eye, [right, up])
    assert np.abs(history[-1]).max() < 1.0, "both foveal views centred on the target within 1°"
    assert np.abs(history[0]).max() > 3.0, "the target started off-centre"
    for eye in range(2):
        for axis in range(2):
            e = history[:, eye, axis]
            big = np.abs(e) > 0.5
            flips = np.count_nonzero(np.diff(np.sign(e[big]))) if big.sum() > 1 else 0
            assert flips <= 1, "no oscillation"


def test_gaze_needs_the_joint_positions_first():
    with pytest.raises(RuntimeError):
        GazeController().update(np.zeros(3), {}, 0.04)


def test_the_gaze_follows_the_turning_hand_with_some_fingertips_lost():
    perception = Perception([])
    hand = np.array([0.1, 0.9, 1.1])
    up = hand + np.array([[0.04, 0.0, 0.1], [0.02, 0.0, 0.12], [0.0, 0.0, 0.13], [-0.02, 0.0, 0.12], [-0.04, 0.0, 0.1]])
    all_seen = FingertipTrack(position=up, confidence=np.ones(5), lost=np.zeros(5, bool))
    target = perception._gaze_target(HandTrack(position=hand, lost=False), all_seen, [], False)
    assert np.allclose(target, up.mean(axis=0))
    # the hand turns its fingers down; only thumb and index are triangulated
    down = up - [0.0, 0.0, 0.2]
    some = FingertipTrack(position=down, confidence=np.r_[1.0, 1.0, 0, 0, 0], lost=np.r_[False, False, True, True, True])
    target = perception._gaze_target(HandTrack(position=hand, lost=False), some, [], False)
    assert np.allclose(target, down.mean(axis=0)), "the lost fingertips' offsets move with the seen ones'"
    # the stereo hand is lost for a set: the gaze stays at the triangulated fingertips with the others' offsets
    target = perception._gaze_target(HandTrack(position=hand, lost=True), some, [], False)
    assert np.allclose(target, down.mean(axis=0))
