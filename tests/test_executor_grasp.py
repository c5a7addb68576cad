"""The grasp controller on the MuJoCo simulator core: a full grasp lifts the cylinder, and every
failure mode aborts safely (hand open, backed off) with its reason. Real physics, no mocks: the
senses come from the simulator; the object and marker tracks from its truth moved by one camera
calibration error (``services.executor.simdrive``)."""

from __future__ import annotations

import numpy as np
import pytest

from grasp import objects as catalog
from grasp.reproduce import reference_primitive_payload
from services.executor.controller import (ExecutorOptions, GraspAbort, GraspController, Primitive, RobotModel,
                                          flex_within_limits)
from services.executor.simdrive import EmulatedCameras, run_grasp
from services.robot_sim.injection import ErrorLevels
from services.robot_sim.simulator import SimConfig, Simulator

OBJECT = "cylinder_medium"
GRASP = "medium_precision_wrap"


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel("right")


@pytest.fixture(scope="module")
def sim() -> Simulator:
    levels = ErrorLevels(encoder_offset_std_rad=np.radians(1.0), ft_noise_std=0.05, seed=3)
    simulator = Simulator(SimConfig(cameras=(), objects=(OBJECT,), errors=levels))
    yield simulator
    simulator.close()


def _controller(robot: RobotModel, grasp_type: str = GRASP, **options) -> GraspController:
    obj = catalog.get_object(OBJECT)
    return GraspController(robot, Primitive.from_payload(grasp_type, reference_primitive_payload(grasp_type)), obj, obj,
                           grasp_type, ExecutorOptions(**options))


def _hand_open(sim: Simulator) -> bool:
    return all(abs(sim.data.ctrl[sim.model.actuator(a).id]) < 1e-9 for a in
               ("Thumb_R_J0", "Index_R_J0", "Middle_R_J0", "Ring_Pinkie_R"))


def test_a_full_grasp_of_the_medium_cylinder_lifts_it(sim, robot):
    sim.reset()
    controller = _controller(robot)
    z0 = sim.object_pose(OBJECT)[2, 3]
    phases, commands = [], []

    def on_tick(sim, out):
        if out.phase != "plan":  # the plan waits for settled sightings, the robot standing still
            commands.append(out.command is not None)
        if not phases or phases[-1] != out.phase:
            phases.append(out.phase)

    out = run_grasp(sim, controller, EmulatedCameras(camera_bias=[0.005, -0.004, 0.003], seed=1), OBJECT,
                    on_tick=on_tick)
    assert out.success, out.reason
    assert phases == ["plan", "ready", "approach", "servo", "close", "lift", "hold"]  # plan: until the sightings settle
    assert all(commands)  # a joint command on every 10 ms tick from the plan on
    assert sim.object_pose(OBJECT)[2, 3] - z0 > 0.08  # ground truth: lifted by the 10 cm lift
    assert {"thumb"} <= set(out.detail["touching"])
    weight_n = catalog.get_object(OBJECT).mass * 9.81
    assert abs(out.detail["load_n"] - weight_n) < 0.5 * weight_n  # the wrist feels the object's weight
    errors = [e for e, p in zip(controller.log["servo_error"], controller.log["phase"]) if p in ("approach", "servo")]
    # the visually measured hand error shrinks from the pre-grasp pose (servo convergence to 3 mm from a
    # free start: test_executor_servo; here the fingers touch the cylinder in the last centimetre)
    assert errors[0] > 0.05 and min(errors) < 0.2 * errors[0]


def test_a_controller_behind_the_simulator_still_lifts_the_cylinder(sim, robot):
    """A loaded executor ticks on the newest joint state only (here every 40 ms): what it
    integrates per tick (the approach, the closing fingers) follows the time that passed (counted
    in ticks, the tripod's fingers closed a quarter as fast and ended without the thumb)."""
    sim.reset()
    z0 = sim.object_pose(OBJECT)[2, 3]
    out = run_grasp(sim, _controller(robot, "tripod"), EmulatedCameras(camera_bias=[0.005, -0.004, 0.003], seed=1),
                    OBJECT, control_every=4)
    assert out.success, out.reason
    assert sim.object_pose(OBJECT)[2, 3] - z0 > 0.08


def test_the_hold_is_judged_over_its_last_ticks_not_one_flickering_reading(sim, robot):
    """The simulated contacts of a held object flicker (a tick reading no touch at all between
    ticks of 0.7 N): a tactile reading of zero on the hold's last ticks and on every fifth before
    does not fail a grasp that holds; and the lift starts where the arm held the hand while it
    closed, not with a jump to the grasp pose."""
    sim.reset()
    z0 = sim.object_pose(OBJECT)[2, 3]
    controller = _controller(robot)
    arm = len(robot.arm_joints)
    commands: dict[str, list[np.ndarray]] = {}

    def dropout(sim, c):
        held = (sim.stamp_ns - c.phase_start_ns) * 1e-9
        return c.phase == "hold" and (held >= c.options.hold_s - 0.025 or sim.tick % 5 == 0)

    def on_tick(sim, out):
        if out.command is not None:
            commands.setdefault(out.phase, []).append(out.command.position[:arm].copy())

    out = run_grasp(sim, controller, EmulatedCameras(camera_bias=[0.005, -0.004, 0.003], seed=1), OBJECT,
                    on_tick=on_tick, touch_dropout=dropout)
    assert out.success, out.reason
    assert sim.object_pose(OBJECT)[2, 3] - z0 > 0.08
    assert np.abs(commands["lift"][0] - commands["close"][-1]).max() < 0.002  # rad: no jump


def test_an_unreachable_object_is_refused_before_the_arm_moves(sim, robot):
    sim.reset()
    far = np.eye(4)
    far[:3, 3] = [1.2, 0.95, 0.96]  # on the far right corner beyond the arm's reach
    sim.spawn([OBJECT], far[None])
    out = run_grasp(sim, _controller(robot), EmulatedCameras(), OBJECT, max_s=5)
    assert not out.success and "out of reach" in out.reason and out.phase == "plan"


def test_an_object_the_cameras_do_not_see_is_refused(sim, robot):
    sim.reset()
    out = run_grasp(sim, _controller(robot), EmulatedCameras(lose_object_after_s=0.0), OBJECT, max_s=5)
    assert not out.success and "does not see" in out.reason


def test_losing_the_marker_mid_grasp_aborts_safely(sim, robot):
    sim.reset()
    out = run_grasp(sim, _controller(robot), EmulatedCameras(lose_marker_after_s=4.7), OBJECT, max_s=14)
    assert not out.success and "lost the hand marker" in out.reason and out.phase == "servo"
    assert _hand_open(sim)
    assert set(out.detail) == {"scale", "yaw"}  # the planned grasp that was tried


def test_losing_the_object_mid_approach_aborts_safely(sim, robot):
    sim.reset()
    out = run_grasp(sim, _controller(robot), EmulatedCameras(lose_object_after_s=2.0), OBJECT, max_s=10)
    assert not out.success and "lost the object" in out.reason and out.phase in ("ready", "approach")
    assert _hand_open(sim)


def test_the_move_to_the_pre_grasp_pose_rides_out_a_short_occlusion(sim, robot):
    sim.reset()
    cameras = EmulatedCameras(lose_object_after_s=2.0, object_back_after_s=2.9)  # the move to pre-grasp ends at 3.1 s
    out = run_grasp(sim, _controller(robot), cameras, OBJECT, max_s=25)
    assert out.success, out.reason


def test_a_cancelled_grasp_opens_the_hand_and_reports_it(sim, robot):
    sim.reset()
    controller = _controller(robot)

    def on_tick(sim, out):
        if sim.time_s >= 1.0:
            controller.cancel()

    out = run_grasp(sim, controller, EmulatedCameras(), OBJECT, max_s=6, on_tick=on_tick)
    assert not out.success and out.reason == "cancelled by request" and _hand_open(sim)


def test_a_grasp_type_not_annotated_for_the_object_is_refused(robot):
    obj = catalog.get_object(OBJECT)
    with pytest.raises(GraspAbort, match="not annotated"):
        GraspController(robot, Primitive.from_payload("tripod", reference_primitive_payload("tripod")), obj, obj,
                        "circular_disk")


def test_a_reachable_grasp_in_an_unnatural_arm_posture_is_not_refused(sim, robot):
    """The yaw screen judges reach only: the disc's power grasp is reachable, though not in the
    arm's reference posture, and the grasp goes on to the pre-grasp move."""
    sim.reset()
    disc = catalog.get_object("disc_medium")
    sim.spawn(["disc_medium"], sim.default_object_pose("disc_medium")[None])
    controller = GraspController(robot, Primitive.from_payload("circular_power", reference_primitive_payload("circular_power")),
                                 disc, disc, "circular_power")
    with pytest.raises(TimeoutError):
        run_grasp(sim, controller, EmulatedCameras(), "disc_medium", max_s=0.5)
    assert controller.phase == "ready", controller.abort_reason


def test_a_saturated_joint_passes_its_flexion_to_the_others_of_its_digit():
    assert np.allclose(flex_within_limits(np.array([0.4, 1.9]), np.pi / 2), [0.4 + 1.9 - np.pi / 2, np.pi / 2])
    assert np.allclose(flex_within_limits(np.array([0.2, 0.3]), np.pi / 2), [0.2, 0.3])
    assert np.allclose(flex_within_limits(np.array([-0.1, 2.0]), 1.0), [1.0, 1.0])


def test_a_hand_following_its_path_is_not_swung_onto_another_arm_branch(robot):
    """When the tracking step stalls (a joint at its limit), the arm IK of a moving hand takes the
    nearest solution: a 15 mm step of the hand moves no joint by more than 0.15 rad (with the
    natural posture as the reference the solution jumped 0.2–0.7 rad, and the hand, swung through
    the workspace, left its approach by 10 cm)."""
    import pinocchio as pin

    controller, arm = _controller(robot), robot.arm
    rng = np.random.default_rng(1)
    stalled = []
    while len(stalled) < 8:
        x = rng.uniform(arm.lower, arm.upper)
        j = rng.integers(len(x))
        x[j] = arm.upper[j] if rng.random() < 0.5 else arm.lower[j]
        q = pin.neutral(arm.model)
        q[arm.q_index] = x
        target = arm.hand_pose(q)
        step = rng.normal(size=3)
        target[:3, 3] += 0.015 * step / np.linalg.norm(step)
        if not arm.track(q, target).reached(controller.options.reach_tolerance_m, 0.05):
            stalled.append((x, q, target))
    moves = []
    for x, q, target in stalled:
        controller._arm_target = x.copy()
        try:
            moves.append(np.abs(controller._solve_arm(q, target, "the hand approach", follow=True) - x).max())
        except GraspAbort:  # beyond the track tolerance from here: aborting is right, a jump is not
            pass
    assert len(moves) >= 6 and max(moves) < 0.15
