"""robot_sim's Simulator driven directly (no zenoh): sensors, cameras, commands, spawn/move,
error injection, ground-truth image points and exact reset."""

from __future__ import annotations

import logging

import services.robot_sim  # noqa: F401  (EGL before mujoco)

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from proto import JointCommand
from services.robot_sim import model as robot
from services.robot_sim.injection import CAMERA_OWN_FRACTION, ErrorLevels
from services.robot_sim.simulator import SimConfig, SimInputError, Simulator


@pytest.fixture(scope="module")
def sim():
    simulator = Simulator(SimConfig(objects=("cylinder_medium", "box_medium")))
    yield simulator
    simulator.close()


@pytest.fixture(autouse=True)
def fresh(sim):
    sim.reset()
    yield


def _pose(x, y, z, yaw=0.0):
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_euler("z", yaw).as_matrix()
    pose[:3, 3] = (x, y, z)
    return pose


def test_sensor_messages_are_valid_and_complete(sim):
    sim.step(3)
    state = sim.joint_state()
    state.encode()
    assert state.stamp_ns == 3 * 10_000_000
    for name in sim.commands.names:  # everything commandable is reported
        assert name in state.names
    for joints in robot.JOINT_GROUPS.values():
        assert set(joints) <= set(state.names)
    wrenches = {w.side: w for w in sim.wrenches()}
    assert set(wrenches) == {"left", "right"}
    tactile = {t.side: t for t in sim.tactile()}
    assert tactile["right"].sensors == list(robot.TOUCH_SENSORS["right"])
    imu = sim.imu()
    assert np.linalg.norm(imu.linear_acceleration) == pytest.approx(9.81, abs=0.2)
    for message in (*wrenches.values(), *tactile.values(), imu):
        message.encode()


def test_commanded_joint_reaches_its_target(sim):
    sim.command(JointCommand(source="test", names=["Elbow_R", "Eye_Left"], position=np.array([-0.6, 0.2])))
    sim.step(150)
    state = sim.joint_state()
    position = dict(zip(state.names, state.position))
    assert position["Elbow_R"] == pytest.approx(-0.6, abs=0.02)
    assert position["Eye_Left"] == pytest.approx(0.2, abs=0.02)


def test_hand_actuators_are_commanded_by_name(sim):
    sim.command(JointCommand(source="test", names=["Ring_Pinkie_R"], position=np.array([0.8])))
    sim.step(150)
    state = dict(zip(sim.joint_state().names, sim.joint_state().position))
    for joint in ("Ring_R_J0", "Ring_R_J1", "Pinkie_R_J0", "Pinkie_R_J1"):
        assert state[joint] == pytest.approx(0.8, abs=0.05)
    assert state["Ring_Pinkie_R"] == pytest.approx(state["Ring_R_J0"], abs=1e-9)


def test_limits_are_enforced_counted_and_logged_once(sim, caplog):
    lower, upper = robot_limits(sim, "Elbow_R")
    with caplog.at_level(logging.WARNING, logger="services.robot_sim.actuation"):
        for _ in range(3):
            outcome = sim.command(JointCommand(source="test", names=["Elbow_R"], position=np.array([upper + 1.0])))
            assert outcome.clamped == ["Elbow_R"]
    assert sim.commands.counts["clamped"] == 3
    assert sum("Elbow_R" in r.getMessage() and "clamped" in r.getMessage() for r in caplog.records) == 1
    sim.step(200)
    position = dict(zip(sim.joint_state().names, sim.joint_state().position))["Elbow_R"]
    assert position <= upper + 0.01


def robot_limits(sim, name):
    i = sim.commands.names.index(name)
    return sim.commands.lower[i], sim.commands.upper[i]


def test_unknown_names_conflicts_and_bad_values_are_counted(sim):
    outcome = sim.command(JointCommand(source="a", names=["Elbow_R", "No_Such_Joint"], position=np.array([-0.5, 0.0])))
    assert outcome.applied == 1 and outcome.unknown == ["No_Such_Joint"]
    outcome = sim.command(JointCommand(source="b", names=["Elbow_R"], position=np.array([-0.4])))
    assert outcome.conflicts == ["Elbow_R"]
    bad = JointCommand(source="a", names=["Elbow_R"], position=np.array([np.nan]))
    assert sim.command(bad).rejected
    counts = sim.commands.counts
    assert counts["unknown"] == 1 and counts["conflicts"] == 1 and counts["rejected"] == 1
    sim.step(2)  # still running, the last valid target (−0.4) applies
    assert sim.commands.targets(sim.time_s)[sim.commands.names.index("Elbow_R")] == pytest.approx(-0.4)


def test_velocity_feed_forward_is_bounded_in_time(sim):
    i = sim.commands.names.index("Neck_3_Yaw")
    start = sim.commands.targets(sim.time_s)[i]
    sim.command(JointCommand(source="t", names=["Neck_3_Yaw"], position=np.array([start]), velocity=np.array([1.0])))
    assert sim.commands.targets(sim.time_s + 0.05)[i] == pytest.approx(start + 0.05)
    assert sim.commands.targets(sim.time_s + 5.0)[i] == pytest.approx(start + 0.1)


def test_camera_set_has_four_frames_with_believed_poses(sim):
    sim.step(1)
    frames = sim.camera_set()
    assert [f"{f.eye}_{f.kind}" for f in frames] == list(robot.CAMERAS)
    assert len({f.set_seq for f in frames}) == 1 and len({f.stamp_ns for f in frames}) == 1
    for frame in frames:
        frame.encode()
        assert frame.image.shape == (480, 640, 3) and frame.image.dtype == np.uint8
        name = f"{frame.eye}_{frame.kind}"
        true_base_cam = np.linalg.inv(robot.base_pose(sim.data)) @ sim.true_camera_pose(name)
        np.testing.assert_allclose(frame.T_base_cam, true_base_cam, atol=1e-9)
        np.testing.assert_allclose(frame.K, robot.camera_intrinsics(sim.model, name))
    assert sim.camera_set()[0].set_seq == frames[0].set_seq + 1


def test_image_noise_has_the_configured_sigma(sim):
    clean = sim.render("left_wide", noise=False).astype(float)
    noisy = sim.render("left_wide").astype(float)
    interior = (clean > 20) & (clean < 235)
    assert np.std((noisy - clean)[interior]) == pytest.approx(2.0, rel=0.1)
    sim.inject_errors(ErrorLevels(image_noise_std=0.0))
    assert np.array_equal(sim.render("left_wide"), sim.render("left_wide", noise=False))


def test_view_culling_leaves_the_image_unchanged(sim):
    sim.demonstrate(sim.catalog["cylinder_medium"].grasp_types[0], "cylinder_medium")
    sim.step(120)
    for camera in robot.CAMERAS:
        culled = sim.render(camera, noise=False)
        alpha = sim.model.geom_rgba[:, 3].copy()
        renderer = sim.renderer()
        renderer.update_scene(sim.data, camera=camera)  # every geom
        assert np.array_equal(renderer.render(), culled), camera
        assert np.array_equal(sim.model.geom_rgba[:, 3], alpha)
        assert 0 < sim._in_view(camera).sum() < sim.model.ngeom


def test_objects_are_rendered_where_projected(sim):
    sim.inject_errors(ErrorLevels(image_noise_std=0.0))
    obj = sim.catalog["cylinder_medium"]
    top = sim.object_pose("cylinder_medium")[:3, 3] + [0, 0, obj.dimensions["height"] / 2]
    (u, v), depth = sim.project("left_wide", top[None])[0][0], sim.project("left_wide", top[None])[1][0]
    assert depth > 0 and 0 <= u < 640 and 0 <= v < 480
    image = sim.render("left_wide")
    pixel = image[int(round(v)) + 2, int(round(u))].astype(float)
    assert np.linalg.norm(pixel / max(pixel.max(), 1) - np.array(obj.rgb) / max(obj.rgb)) < 0.35


def test_an_unchanged_view_reuses_its_image_and_a_change_draws_anew(sim):
    sim.step(30)  # the objects have settled
    first = sim.render("left_foveal", noise=False)
    drawn = sim.render_stats["drawn"]
    reused = sim.render_stats["reused"]
    again = sim.render("left_foveal", noise=False)
    assert sim.render_stats["reused"] == reused + 1 and sim.render_stats["drawn"] == drawn
    np.testing.assert_array_equal(again, first)
    drawn = sim.render_stats["drawn"]
    np.testing.assert_array_equal(sim.render("left_foveal", noise=False, reuse=False), first)  # a fresh draw
    assert sim.render_stats["drawn"] == drawn + 1
    assert not np.shares_memory(again, sim.render("left_foveal", noise=False))
    moved = sim.object_pose("cylinder_medium")
    moved[0, 3] += 0.03
    sim.spawn(["cylinder_medium"], moved[None], replace_others=False)
    drawn = sim.render_stats["drawn"]
    assert not np.array_equal(sim.render("left_foveal", noise=False), first)
    assert sim.render_stats["drawn"] == drawn + 1
    noisy = [sim.render("left_foveal") for _ in range(2)]
    assert not np.array_equal(noisy[0], noisy[1])  # a reused image still gets fresh noise


def test_spawn_moves_places_and_parks_objects(sim):
    sim.spawn(["sphere_large"], _pose(0.4, 0.65, 1.0)[None], replace_others=False)
    assert set(sim.gt_objects().object_ids) == {"cylinder_medium", "box_medium", "sphere_large"}
    sim.step(100)
    gt = sim.gt_objects()
    pose = gt.poses[gt.object_ids.index("sphere_large")]
    radius = sim.catalog["sphere_large"].dimensions["radius"]
    assert pose[2, 3] == pytest.approx(0.90 + radius, abs=2e-3)  # dropped onto the table
    sim.spawn(["box_medium"], _pose(0.0, 0.55, 0.95, yaw=0.3)[None], replace_others=True)
    assert sim.gt_objects().object_ids == ["box_medium"]
    assert sim.object_pose("cylinder_medium")[1, 3] < -2.0  # parked behind the robot


@pytest.mark.parametrize(
    "ids, poses, message",
    [
        (["teapot"], [np.eye(4)], "unknown object"),
        (["box_small", "box_small"], [np.eye(4), np.eye(4)], "twice"),
        (["box_small"], [np.diag([1.0, 1.0, -1.0, 1.0])], "rotation"),
        (["box_small"], [_pose(0, 0, 9.0)], "workspace"),
        (["box_small"], [np.full((4, 4), np.inf)], "finite"),
        (["box_small"], [], "poses"),
        (["box_small"], [_pose(0.2, 0.6, 0.93)], "sink"),  # into the table
        (["box_small"], [_pose(0.2, 0.6, 0.96)], "sink"),  # into the cylinder already there
    ],
)
def test_bad_spawn_requests_are_refused_and_change_nothing(sim, ids, poses, message):
    before = sim.data.qpos.copy()
    in_scene = set(sim.in_scene)
    with pytest.raises(SimInputError, match=message):
        sim.spawn(ids, np.array(poses).reshape(-1, 4, 4), replace_others=False)
    assert np.array_equal(sim.data.qpos, before)
    assert sim.in_scene == in_scene


def test_encoder_offsets_shift_readings_and_camera_belief(sim):
    truth = sim.joint_state().position.copy()
    true_poses = sim.believed_camera_poses()
    sim.inject_errors(ErrorLevels(encoder_offset_std_rad=0.01, seed=3))
    offsets = sim.errors.encoder_offsets
    assert np.abs(offsets).max() > 0
    n = len(sim.layout.joint_names)
    np.testing.assert_allclose(sim.joint_state().position[:n] - truth[:n], offsets, atol=1e-12)
    believed = sim.believed_camera_poses()
    assert np.linalg.norm(believed["left_wide"][:3, 3] - true_poses["left_wide"][:3, 3]) > 1e-4
    sim.inject_errors(ErrorLevels(encoder_offset_std_rad=0.01, seed=3))
    np.testing.assert_array_equal(sim.errors.encoder_offsets, offsets)  # seeded


def test_camera_extrinsic_error_is_one_head_error_shared_by_the_cameras(sim):
    """5 mm / 1° of head calibration error move every camera by about that much, but the cameras
    move together: their relative poses (the stereo geometry) stay within the small per-camera part."""
    true_poses = sim.believed_camera_poses()
    translation, rotation = 0.005, np.deg2rad(1.0)
    sim.inject_errors(ErrorLevels(camera_translation_m=translation, camera_rotation_rad=rotation, seed=1))
    believed = sim.believed_camera_poses()
    own = CAMERA_OWN_FRACTION
    for name, pose in believed.items():
        delta = np.linalg.inv(true_poses[name]) @ pose
        assert Rotation.from_matrix(delta[:3, :3]).magnitude() == pytest.approx(rotation, abs=own * rotation * 1.01)
        # the head rotates about the cameras' centre, the cameras lie within 7 cm of it
        assert abs(np.linalg.norm(delta[:3, 3]) - translation) < own * translation + rotation * 0.07
    for a, b in (("left_foveal", "right_foveal"), ("left_wide", "right_wide"), ("left_wide", "left_foveal")):
        true_relative = np.linalg.inv(true_poses[a]) @ true_poses[b]
        relative_error = np.linalg.inv(true_relative) @ np.linalg.inv(believed[a]) @ believed[b]
        assert Rotation.from_matrix(relative_error[:3, :3]).magnitude() <= 2 * own * rotation * 1.01
        assert np.linalg.norm(relative_error[:3, 3]) <= 2 * own * (translation + rotation * 0.1)
        shared = np.linalg.inv(true_poses[a]) @ believed[a]
        assert Rotation.from_matrix(shared[:3, :3]).magnitude() > 5 * 2 * own * rotation


def test_ft_and_joint_noise(sim):
    sim.inject_errors(ErrorLevels(ft_noise_std=0.5, joint_noise_std_rad=0.001, seed=2))
    forces = np.array([sim.wrenches()[1].force for _ in range(400)])
    assert forces.std(axis=0) == pytest.approx([0.5] * 3, rel=0.2)
    n = len(sim.layout.joint_names)
    readings = np.array([sim.errors.joint_readings(np.zeros(n)) for _ in range(100)])
    assert readings.std() == pytest.approx(0.001, rel=0.2)


@pytest.mark.parametrize("levels", [dict(image_noise_std=-1.0), dict(camera_rotation_rad=2.0),
                                    dict(encoder_offset_std_rad=float("nan")), dict(seed=-1)])
def test_bad_error_levels_are_refused(levels):
    with pytest.raises(ValueError):
        ErrorLevels(**levels)


def test_reset_restores_the_initial_state_bit_for_bit(sim):
    initial_qpos, initial_qvel = sim.data.qpos.copy(), sim.data.qvel.copy()
    sim.step(20)
    first_run = sim.data.qpos.copy()
    sim.reset()
    sim.command(JointCommand(source="t", names=["Shoulder_1_R", "Ring_Pinkie_R"], position=np.array([-0.8, 1.0])))
    sim.spawn(["disc_large"], _pose(0.0, 0.6, 1.1)[None], replace_others=False)
    sim.inject_errors(ErrorLevels(encoder_offset_std_rad=0.02, seed=5))
    sim.demonstrate("pinch" if "pinch" in sim.catalog["cylinder_medium"].grasps else
                    sim.catalog["cylinder_medium"].grasp_types[0], "cylinder_medium")
    sim.step(120)
    sim.reset()
    assert np.array_equal(sim.data.qpos, initial_qpos)
    assert np.array_equal(sim.data.qvel, initial_qvel)
    assert sim.tick == 0 and sim.playback is None and sim.errors.levels == ErrorLevels()
    assert sorted(sim.gt_objects().object_ids) == ["box_medium", "cylinder_medium"]
    assert sim.hand.scale == 1.0
    sim.step(20)
    assert np.array_equal(sim.data.qpos, first_run)  # and the run after it repeats exactly


def test_a_bad_reset_seed_is_refused_and_changes_nothing(sim):
    sim.step(3)
    with pytest.raises(SimInputError, match="seed"):
        sim.reset(seed=-5)
    assert sim.tick == 3


def test_state_summary(sim):
    state = sim.state()
    assert state["in_scene"] == ["box_medium", "cylinder_medium"]
    assert state["demonstration"] is None
    assert set(state["joints"]) == set(sim.commands.names)
    assert state["joint_groups"]["right_hand"] == list(robot.HAND_ACTUATORS["right"])
    assert len(state["objects"]) >= 12


def test_gaze_command_centres_a_point_in_both_foveal_views(sim):
    point = np.array([-0.05, 0.70, 1.00])
    command = sim.gaze_command(point)
    assert set(command.names) >= {"Neck_1_Pitch", "Eye_Left", "Eye_Right"}
    sim.command(command)
    sim.step(200)
    for camera in ("left_foveal", "right_foveal"):
        (u, v), depth = sim.project(camera, point[None])[0][0], sim.project(camera, point[None])[1][0]
        assert depth > 0
        assert abs(u - 319.5) < 15 and abs(v - 239.5) < 15, (camera, u, v)
    with pytest.raises(SimInputError):
        sim.gaze_command(np.array([np.nan, 0.0, 1.0]))


def test_initial_gaze_sees_the_default_object_place(sim):
    centre = sim.object_pose("cylinder_medium")[:3, 3]
    for camera in robot.CAMERAS:
        uv, depth = sim.project(camera, centre[None])
        assert depth[0] > 0 and 0 < uv[0, 0] < 640 and 0 < uv[0, 1] < 480, camera


def test_imu_orientation_is_the_head_frame(sim):
    imu = sim.imu()
    site = sim.data.site_xmat[sim.layout.imu.site].reshape(3, 3)
    expected = Rotation.from_matrix(site).as_quat()
    assert abs(np.dot(np.roll(expected, 1), imu.orientation)) == pytest.approx(1.0, abs=1e-6)


def test_the_right_hand_reaches_the_default_object_place(sim):
    """Position IK of the right TCP onto the object centre on the table (the scene is in reach)."""
    from scipy.optimize import least_squares

    model, data = sim.model, mujoco.MjData(sim.model)
    data.qpos[:] = sim.data.qpos
    ids = [model.joint(n).id for n in robot.ARM_JOINTS["right"]]
    adr, (low, high) = model.jnt_qposadr[ids], model.jnt_range[ids].T
    tcp = model.site(robot.TCP_SITES["right"]).id
    target = sim.object_pose("cylinder_medium")[:3, 3]

    def residual(q):
        data.qpos[adr] = q
        mujoco.mj_kinematics(model, data)
        return data.site_xpos[tcp] - target

    solution = least_squares(residual, np.clip(data.qpos[adr], low, high), bounds=(low, high))
    assert np.linalg.norm(solution.fun) < 1e-3


def test_robot_hand_ground_truth(sim):
    sim.step(2)
    hands = {h.side: h for h in sim.gt_robot_hands()}
    right = hands["right"]
    right.encode()
    site = sim.model.site(robot.HAND_FRAME_SITES["right"]).id
    np.testing.assert_allclose(right.pose[:3, 3], sim.data.site_xpos[site])
    tips = [sim.data.site_xpos[sim.model.site(n).id] for n in robot.FINGERTIP_SITES["right"]]
    np.testing.assert_allclose(right.fingertips, tips)
    np.testing.assert_allclose(right.marker, sim.data.site_xpos[sim.model.site(robot.MARKER_SITES["right"]).id])
    assert right.contacts == []  # nothing touches the hand at rest
    assert hands["left"].marker[0] < 0 < right.marker[0]


def test_a_diverging_simulation_is_restored_not_left_in_the_zero_pose(sim):
    initial = sim.data.qpos.copy()
    sim.step(5)
    dof = sim.model.jnt_dofadr[sim.model.joint("object_cylinder_medium").id]
    sim.data.qvel[dof] = np.nan  # what an exploding contact would leave behind
    sim.step()
    assert sim.instabilities == 1 and sim.state()["instabilities"] == 1
    assert np.array_equal(sim.data.qpos, initial) and sim.tick == 0
    sim.step(3)
    assert np.isfinite(sim.data.qpos).all() and sim.tick == 3


def test_foveal_cameras_can_be_rendered_only_while_demonstrating():
    sim = Simulator(SimConfig(foveal="demonstrating"))
    try:
        assert [f"{f.eye}_{f.kind}" for f in sim.camera_set()] == ["left_wide", "right_wide"]
        assert [f"{p.eye}_{p.kind}" for p in sim.image_points()] == ["left_wide", "right_wide"]
        sim.demonstrate(sim.catalog["cylinder_medium"].grasp_types[0], "cylinder_medium")
        assert len(sim.camera_set()) == 4 and len(sim.image_points()) == 4
    finally:
        sim.close()
    with pytest.raises(ValueError):
        SimConfig(foveal="sometimes")
