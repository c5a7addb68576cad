"""The ARMAR-IIIb model: geometry against the reference tables, Pinocchio agreement, actuation,
hand coupling and grasping, F/T, IMU and camera projection.

Reference numbers are copied from shared/reference/armar3b.md (mm, base frame x = right,
y = forward, z = up, zero pose).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

import pinocchio  # noqa: E402

from services.robot_sim import kinematics, model as robot  # noqa: E402

# Joint anchors (mm) and axes at zero pose, reference §1.2, §1.3, §1.4 and §2.2.
REFERENCE_JOINTS = {
    "X_Platform": ((0, 0, 0), (1, 0, 0)),
    "Y_Platform": ((0, 0, 0), (0, 1, 0)),
    "Yaw_Platform": ((0, 0, 0), (0, 0, 1)),
    "Hip_Pitch": ((0, 158, 890), (1, 0, 0)),
    "Hip_Roll": ((0, 158, 890), (0, 1, 0)),
    "Hip_Yaw": ((0, 158, 890), (0, 0, 1)),
    "Neck_1_Pitch": ((0, 123, 1493), (-1, 0, 0)),
    "Neck_2_Roll": ((0, 123, 1493), (0, 1, 0)),
    "Neck_3_Yaw": ((0, 123, 1493), (0, 0, -1)),
    "Head_Tilt": ((0, 123, 1613), (1, 0, 0)),
    "Cameras": ((0, 223, 1667.5), (1, 0, 0)),
    "Eye_Left": ((-46.5, 223, 1667.5), (0, 0, -1)),
    "Eye_Right": ((46.5, 223, 1667.5), (0, 0, -1)),
    "Shoulder_1_R": ((232, 123, 1375), (-1, 0, 0)),
    "Shoulder_2_R": ((232, 123, 1375), (0, -1, 0)),
    "Upperarm_R": ((232, 123, 1375), (-0.259, 0, 0.966)),
    "Elbow_R": ((312.2, 143, 1075.6), (0.966, 0, 0.259)),
    "Underarm_R": ((319.5, 143, 1077.5), (0, -1, 0)),
    "Wrist_1_R": ((319.5, 383, 1077.5), (0.259, 0, -0.966)),
    "Wrist_2_R": ((319.5, 383, 1077.5), (-0.966, 0, -0.259)),
    "Shoulder_1_L": ((-232, 123, 1375), (-1, 0, 0)),
    "Shoulder_2_L": ((-232, 123, 1375), (0, 1, 0)),
    "Upperarm_L": ((-232, 123, 1375), (-0.259, 0, -0.966)),
    "Elbow_L": ((-312.2, 143, 1075.6), (0.966, 0, -0.259)),
    "Underarm_L": ((-319.5, 143, 1077.5), (0, 1, 0)),
    "Wrist_1_L": ((-319.5, 383, 1077.5), (0.259, 0, 0.966)),
    "Wrist_2_L": ((-319.5, 383, 1077.5), (-0.966, 0, 0.259)),
    "Hand_Palm_2_R": ((330.3, 488.2, 1089.4), (0.966, 0, 0.259)),
    "Thumb_R_J0": ((306.8, 488.2, 1124.7), (-0.966, 0, -0.259)),
    "Thumb_R_J1": ((296.4, 488.2, 1163.6), (-0.966, 0, -0.259)),
    "Index_R_J0": ((330.3, 528.4, 1089.4), (0.966, 0, 0.259)),
    "Index_R_J1": ((330.3, 568.6, 1089.4), (0.966, 0, 0.259)),
    "Middle_R_J0": ((304.2, 528.6, 1082.4), (0.966, 0, 0.259)),
    "Middle_R_J1": ((304.2, 568.8, 1082.4), (0.966, 0, 0.259)),
    "Ring_R_J0": ((281.0, 528.6, 1076.2), (0.966, 0, 0.259)),
    "Ring_R_J1": ((281.0, 568.8, 1076.2), (0.966, 0, 0.259)),
    "Pinkie_R_J0": ((259.8, 528.6, 1070.5), (0.966, 0, 0.259)),
    "Pinkie_R_J1": ((259.8, 568.8, 1070.5), (0.966, 0, 0.259)),
}
# Left hand (§2.2): negate x of the anchors and the z component of the axes.
for _name in [n for n in REFERENCE_JOINTS if n.endswith(("_R_J0", "_R_J1")) or n == "Hand_Palm_2_R"]:
    (_x, _y, _z), (_ax, _ay, _az) = REFERENCE_JOINTS[_name]
    REFERENCE_JOINTS[_name.replace("_R", "_L")] = ((-_x, _y, _z), (_ax, _ay, -_az))

# Joint limits (rad), [S3U]; Head_Tilt from [S2] (±45°), fingers 0..π/2 (estimated, §1.5).
REFERENCE_LIMITS = {
    "Yaw_Platform": (-6.2832, 6.2832), "Hip_Pitch": (-0.7854, 0.7854), "Hip_Roll": (-0.7854, 0.7854),
    "Hip_Yaw": (-2.2689, 2.2689), "Neck_1_Pitch": (-0.7854, 0.6458), "Neck_2_Roll": (-0.7854, 0.7854),
    "Neck_3_Yaw": (-2.0944, 2.0944), "Head_Tilt": (-0.7854, 0.7854), "Cameras": (-0.3491, 0.0873),
    "Eye_Left": (-0.5236, 0.5236), "Eye_Right": (-0.5236, 0.5236),
    "Shoulder_1_R": (-1.8675, 0.7330), "Shoulder_2_R": (-0.2443, 1.6581), "Upperarm_R": (-1.9024, 1.2217),
    "Elbow_R": (-1.5708, 0.5236), "Underarm_R": (-1.5708, 3.4907), "Wrist_1_R": (-0.3892, 0.3979),
    "Wrist_2_R": (-0.5411, 0.6458),
    "Shoulder_1_L": (-1.8675, 0.7330), "Shoulder_2_L": (-0.2443, 1.6581), "Upperarm_L": (-1.2217, 1.2217),
    "Elbow_L": (-1.5708, 0.3316), "Underarm_L": (-1.5708, 2.7576), "Wrist_1_L": (-0.5061, 0.5236),
    "Wrist_2_L": (-0.6632, 0.7679),
    "Hand_Palm_2_R": (-1.5708, 1.5708), "Hand_Palm_2_L": (-1.5708, 1.5708),
}

# Link masses (kg), reference §1.6.
REFERENCE_MASSES = {
    "platform": 100.0, "hip_pitch_link": 10.0, "hip_roll_link": 10.0, "torso": 15.415, "head_base": 4.0,
    "neck_1_link": 4.0, "neck_2_link": 2.0, "neck_3_link": 2.0, "head": 6.79877, "eye_tilt_link": 0.2,
    "eye_left": 0.1, "eye_right": 0.1,
    **{f"{stem}_{c}_link": mass for c in "RL" for stem, mass in (
        ("shoulder_1", 3.65), ("shoulder_2", 2.5), ("upperarm", 1.55685), ("elbow", 1.15744),
        ("underarm", 2.26566), ("wrist_1", 1.29945))},
}

# Other reference points at zero pose (mm): TCP (§2.3), head IMU (§4), camera frames (§3.2,
# with the wide camera 15 mm above and the foveal 15 mm below the eye's camera frame).
REFERENCE_POINTS = {
    ("site", "right_tcp"): (319.5, 553, 1077.5),
    ("site", "left_tcp"): (-319.5, 553, 1077.5),
    ("site", "right_hand_frame"): (319.5, 423, 1077.5),
    ("site", "left_hand_frame"): (-319.5, 423, 1077.5),
    ("site", "right_ft"): (319.5, 383, 1077.5),
    ("site", "head_imu"): (0, 123, 1677.5),
    ("camera", "left_wide"): (-46.5, 243, 1682.5),
    ("camera", "left_foveal"): (-46.5, 243, 1652.5),
    ("camera", "right_wide"): (46.5, 243, 1682.5),
    ("camera", "right_foveal"): (46.5, 243, 1652.5),
}


@pytest.fixture(scope="module")
def mj_model() -> mujoco.MjModel:
    return robot.load_model()


def _zero_pose(m: mujoco.MjModel) -> mujoco.MjData:
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return d


def _set_joints(m: mujoco.MjModel, d: mujoco.MjData, values: dict[str, float]) -> None:
    for joint, value in values.items():
        d.qpos[m.joint(joint).qposadr[0]] = value


def _step(m: mujoco.MjModel, d: mujoco.MjData, seconds: float) -> None:
    mujoco.mj_step(m, d, nstep=int(round(seconds / m.opt.timestep)))


def test_model_is_flat_and_complete(mj_model):
    text = robot.MODEL_PATH.read_text()
    assert "<include" not in text and "<default" not in text and "class=" not in text
    assert mj_model.opt.timestep == pytest.approx(0.002)
    assert mj_model.nq == mj_model.nv == 49 == mj_model.njnt
    assert mj_model.nu == 43
    joints = [n for group in robot.JOINT_GROUPS.values() for n in group]
    actuators = [n for group in robot.ACTUATOR_GROUPS.values() for n in group]
    assert sorted(joints) == sorted(mj_model.joint(i).name for i in range(mj_model.njnt))
    assert sorted(actuators) == sorted(mj_model.actuator(i).name for i in range(mj_model.nu))
    for side in robot.SIDES:
        assert len(robot.ARM_JOINTS[side]) == 7 and len(robot.HAND_JOINTS[side]) == 11
        assert len(robot.HAND_ACTUATORS[side]) == 8
        coupled = [joint for pairs in robot.HAND_COUPLING[side].values() for joint, _ in pairs]
        assert sorted(coupled) == sorted(robot.HAND_JOINTS[side])
        for name in (*robot.TOUCH_SENSORS[side], *robot.FT_SENSORS[side]):
            mj_model.sensor(name)
        for name in (*robot.FINGERTIP_SITES[side], *robot.TOUCH_SITES[side], robot.HAND_FRAME_SITES[side],
                     robot.MARKER_SITES[side], robot.TCP_SITES[side], robot.FT_SITES[side]):
            mj_model.site(name)
    for name in robot.IMU_SENSORS:
        mj_model.sensor(name)
    for name in robot.CAMERAS:
        assert tuple(mj_model.cam_resolution[mj_model.camera(name).id]) == robot.CAMERA_RESOLUTION
    assert mj_model.vis.quality.shadowsize == 0 and mj_model.vis.quality.offsamples == 0
    assert (mj_model.vis.global_.offwidth, mj_model.vis.global_.offheight) == (640, 480)
    assert np.all(mj_model.mat_reflectance == 0)


def test_generator_reproduces_committed_file(tmp_path):
    from services.robot_sim.models import generate_armar3b

    regenerated = generate_armar3b.write_model(tmp_path / "armar3b.xml").read_text()
    assert regenerated == robot.MODEL_PATH.read_text(), "armar3b.xml is stale: run the generator"


def test_joint_anchors_axes_and_limits_match_reference(mj_model):
    d = _zero_pose(mj_model)
    assert set(REFERENCE_JOINTS) == {mj_model.joint(i).name for i in range(mj_model.njnt)}
    for name, (anchor_mm, axis) in REFERENCE_JOINTS.items():
        j = mj_model.joint(name).id
        np.testing.assert_allclose(d.xanchor[j] * 1000, anchor_mm, atol=1.0, err_msg=name)
        np.testing.assert_allclose(d.xaxis[j], axis, atol=1e-3, err_msg=name)
    for name, limits in REFERENCE_LIMITS.items():
        np.testing.assert_allclose(mj_model.jnt_range[mj_model.joint(name).id], limits, atol=1e-4, err_msg=name)
    for side in "RL":
        for digit in ("Thumb", "Index", "Middle", "Ring", "Pinkie"):
            for k in (0, 1):
                np.testing.assert_allclose(mj_model.jnt_range[mj_model.joint(f"{digit}_{side}_J{k}").id],
                                           (0, np.pi / 2), atol=1e-6)


def test_reference_points_and_masses(mj_model):
    d = _zero_pose(mj_model)
    for (kind, name), point_mm in REFERENCE_POINTS.items():
        pos = d.site(name).xpos if kind == "site" else d.camera(name).xpos
        np.testing.assert_allclose(pos * 1000, point_mm, atol=1.0, err_msg=name)
    for body, mass in REFERENCE_MASSES.items():
        assert mj_model.body(body).mass[0] == pytest.approx(mass, rel=1e-6), body
    for side in "RL":
        for digit in robot.DIGITS:
            assert 0.005 <= mj_model.body(f"{digit}_0_{side}").mass[0] <= 0.010
            assert 0.020 <= mj_model.body(f"{digit}_1_{side}").mass[0] <= 0.050
        assert 0.2 <= mj_model.body(f"hand_{side}").mass[0] <= 0.4
        assert 0.2 <= mj_model.body(f"palm_2_{side}").mass[0] <= 0.4


@pytest.mark.parametrize("pose, tcp_mm", [
    ({"Elbow_R": -np.pi / 2}, (425.6, 143, 681.5)),  # arm straight down (§5)
    ({"Shoulder_1_R": -np.pi / 2, "Elbow_R": -np.pi / 2}, (425.6, 816.5, 1395)),  # straight forward
])
def test_reference_arm_poses_put_the_tcp_where_the_reference_says(mj_model, pose, tcp_mm):
    d = mujoco.MjData(mj_model)
    _set_joints(mj_model, d, pose)
    mujoco.mj_kinematics(mj_model, d)
    np.testing.assert_allclose(d.site("right_tcp").xpos * 1000, tcp_mm, atol=1.5)


@pytest.mark.parametrize("joint, value, direction, cameras", [
    ("Eye_Left", 0.3, (1, 0, 0), ("left_wide", "left_foveal")),  # + = look right
    ("Eye_Right", 0.3, (1, 0, 0), ("right_wide", "right_foveal")),
    ("Cameras", 0.08, (0, 0, 1), robot.CAMERAS),  # + = look up
    ("Neck_3_Yaw", 0.3, (1, 0, 0), robot.CAMERAS),  # + = turn head right
    ("Neck_1_Pitch", 0.3, (0, 0, -1), robot.CAMERAS),  # + = nod forward
    ("Hip_Yaw", 0.3, (-1, 0, 0), robot.CAMERAS),  # + = turn left
])
def test_gaze_follows_the_reference_sign_conventions(mj_model, joint, value, direction, cameras):
    d = mujoco.MjData(mj_model)
    mujoco.mj_forward(mj_model, d)
    for camera in robot.CAMERAS:
        np.testing.assert_allclose(robot.camera_pose_opencv(d, camera)[:3, 2], (0, 1, 0), atol=1e-12)
    _set_joints(mj_model, d, {joint: value})
    mujoco.mj_forward(mj_model, d)
    for camera in robot.CAMERAS:
        moved = robot.camera_pose_opencv(d, camera)[:3, 2] @ (0, 1, 0) < 1 - 1e-9
        assert moved == (camera in cameras), camera
    for camera in cameras:
        view = robot.camera_pose_opencv(d, camera)[:3, 2]
        assert view @ np.asarray(direction, float) > 0.05, camera


@pytest.mark.parametrize("side", robot.SIDES)
@pytest.mark.parametrize("joint, tip, hand_axis, sign", [
    ("Index_{c}_J0", "index", 0, -1),  # + = flex: fingers curl towards the palm side (-x)
    ("Pinkie_{c}_J1", "pinkie", 0, -1),
    ("Hand_Palm_2_{c}", "middle", 0, -1),  # + = cup the palm
    ("Thumb_{c}_J0", "thumb", 2, 1),  # + = the thumb swings towards the fingertips (+z)
])
def test_hand_joints_flex_towards_the_palm(mj_model, side, joint, tip, hand_axis, sign):
    c = "R" if side == "right" else "L"
    d = mujoco.MjData(mj_model)
    mujoco.mj_kinematics(mj_model, d)
    frame = d.site(robot.HAND_FRAME_SITES[side])
    rotation, origin = frame.xmat.reshape(3, 3).copy(), frame.xpos.copy()
    before = rotation.T @ (d.site(f"{side}_{tip}_tip").xpos - origin)
    _set_joints(mj_model, d, {joint.format(c=c): 0.4})
    mujoco.mj_kinematics(mj_model, d)
    after = rotation.T @ (d.site(f"{side}_{tip}_tip").xpos - origin)
    assert sign * (after[hand_axis] - before[hand_axis]) > 0.01


def test_zero_pose_hand_frame_orientation(mj_model):
    """Right hand at zero pose: x = (0.259, 0, -0.966), y = (-0.966, 0, -0.259), z = (0, 1, 0) (§2.1)."""
    d = _zero_pose(mj_model)
    right = d.site("right_hand_frame").xmat.reshape(3, 3)
    np.testing.assert_allclose(right, [[0.259, -0.966, 0], [0, 0, 1], [-0.966, -0.259, 0]], atol=1e-3)
    left = d.site("left_hand_frame").xmat.reshape(3, 3)
    np.testing.assert_allclose(left, np.diag([-1, 1, 1]) @ right @ np.diag([1, -1, 1]), atol=1e-9)
    # Index on -y of the right hand, on +y of the left hand; the palm normal -x faces up.
    for side, sign in (("right", -1), ("left", 1)):
        frame = d.site(f"{side}_hand_frame")
        offset = frame.xmat.reshape(3, 3).T @ (d.site(f"{side}_index_tip").xpos - frame.xpos)
        assert np.sign(offset[1]) == sign and offset[2] > 0.18
        assert -frame.xmat.reshape(3, 3)[2, 0] > 0.9


def test_pinocchio_and_mujoco_forward_kinematics_agree(mj_model):
    pin_model, pin_data = kinematics.load_pinocchio_model(mj_model)
    order = kinematics.JointOrder.between(mj_model, pin_model)
    assert pin_model.nq == mj_model.nq and set(order.names) == set(REFERENCE_JOINTS)
    frames = [("camera", name) for name in robot.CAMERAS] + [
        ("site", name) for side in robot.SIDES for name in (
            robot.HAND_FRAME_SITES[side], robot.TCP_SITES[side], robot.MARKER_SITES[side],
            robot.FT_SITES[side], *robot.FINGERTIP_SITES[side])] + [("site", robot.IMU_SITE)]
    low, high = mj_model.jnt_range[:, 0].copy(), mj_model.jnt_range[:, 1].copy()
    unbounded = ~mj_model.jnt_limited.astype(bool)
    low[unbounded], high[unbounded] = -2.0, 2.0
    rng = np.random.default_rng(7)
    d = mujoco.MjData(mj_model)
    for _ in range(25):
        d.qpos[:] = rng.uniform(low, high)
        mujoco.mj_kinematics(mj_model, d)
        mujoco.mj_camlight(mj_model, d)
        q = order.to_pinocchio(d.qpos)
        np.testing.assert_array_equal(order.to_mujoco(q, np.zeros(mj_model.nq)), d.qpos)
        for kind, name in frames:
            pose = kinematics.frame_pose(pin_model, pin_data, q, name)
            if kind == "camera":
                expected = robot.camera_pose_opencv(d, name)
            else:
                expected = np.eye(4)
                expected[:3, :3] = d.site(name).xmat.reshape(3, 3)
                expected[:3, 3] = d.site(name).xpos
            np.testing.assert_allclose(pose[:3, 3], expected[:3, 3], atol=1e-6, err_msg=name)
            np.testing.assert_allclose(pose[:3, :3], expected[:3, :3], atol=1e-6, err_msg=name)


def test_joint_order_works_on_a_composed_scene(mj_model):
    """A scene with free objects (extra qpos entries) still maps robot joints by name."""
    spec = robot.load_spec()
    for name, pos in (("object_a", [0.2, 0.6, 1.0]), ("object_b", [0.0, 0.7, 1.0])):
        body = spec.worldbody.add_body(name=name, pos=pos)
        body.add_freejoint(name=name)
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.03, 0, 0])
    scene = spec.compile()
    assert scene.nq == mj_model.nq + 14
    pin_model, pin_data = kinematics.load_pinocchio_model(mj_model)
    order = kinematics.JointOrder.between(scene, pin_model)
    d = mujoco.MjData(scene)
    d.qpos[:] = np.random.default_rng(11).uniform(-0.3, 0.3, scene.nq)
    mujoco.mj_kinematics(scene, d)
    pose = kinematics.frame_pose(pin_model, pin_data, order.to_pinocchio(d.qpos), "left_index_tip")
    np.testing.assert_allclose(pose[:3, 3], d.site("left_index_tip").xpos, atol=1e-9)


def test_pinocchio_jacobian_matches_mujoco(mj_model):
    pin_model, pin_data = kinematics.load_pinocchio_model(mj_model)
    order = kinematics.JointOrder.between(mj_model, pin_model)
    d = mujoco.MjData(mj_model)
    _set_joints(mj_model, d, {"Shoulder_1_R": -0.7, "Elbow_R": -0.4, "Underarm_R": 0.6, "Hip_Yaw": 0.2})
    mujoco.mj_kinematics(mj_model, d)
    mujoco.mj_comPos(mj_model, d)
    jacp, jacr = np.zeros((3, mj_model.nv)), np.zeros((3, mj_model.nv))
    mujoco.mj_jacSite(mj_model, d, jacp, jacr, mj_model.site("right_tcp").id)
    jac = kinematics.frame_jacobian(pin_model, pin_data, order.to_pinocchio(d.qpos), "right_tcp")
    np.testing.assert_allclose(jac[:3], jacp[:, order.qpos_of_q], atol=1e-9)
    np.testing.assert_allclose(jac[3:], jacr[:, order.qpos_of_q], atol=1e-9)
    with pytest.raises(KeyError):
        kinematics.frame_pose(pin_model, pin_data, order.to_pinocchio(d.qpos), "no_such_frame")
    arm = kinematics.q_indices(pin_model, robot.ARM_JOINTS["right"])
    arm_dofs = [mj_model.joint(n).dofadr[0] for n in robot.ARM_JOINTS["right"]]
    np.testing.assert_allclose(jac[:3, arm], jacp[:, arm_dofs], atol=1e-9)
    with pytest.raises(KeyError):
        kinematics.q_indices(pin_model, ["Elbow_X"])


def test_pinocchio_mass_matrix_matches_mujoco(mj_model):
    """Pinocchio reads the same inertias and armatures: joint-space inertia agrees."""
    pin_model, pin_data = kinematics.load_pinocchio_model(mj_model)
    order = kinematics.JointOrder.between(mj_model, pin_model)
    d = mujoco.MjData(mj_model)
    d.qpos[:] = np.random.default_rng(3).uniform(-0.4, 0.4, mj_model.nq)
    mujoco.mj_forward(mj_model, d)
    expected = np.zeros((mj_model.nv, mj_model.nv))
    mujoco.mj_fullM(mj_model, d, expected)
    inertia = pinocchio.crba(pin_model, pin_data, order.to_pinocchio(d.qpos))
    inertia = np.triu(inertia) + np.triu(inertia, 1).T
    np.testing.assert_allclose(inertia, expected[np.ix_(order.qpos_of_q, order.qpos_of_q)], atol=1e-9)


def test_base_frame_follows_the_platform(mj_model):
    d = mujoco.MjData(mj_model)
    mujoco.mj_forward(mj_model, d)
    cam_in_base = np.linalg.inv(robot.base_pose(d)) @ robot.camera_pose_opencv(d, "left_foveal")
    np.testing.assert_allclose(robot.base_pose(d), np.eye(4), atol=1e-12)
    _set_joints(mj_model, d, {"X_Platform": 0.4, "Y_Platform": -0.2, "Yaw_Platform": 0.7})
    mujoco.mj_forward(mj_model, d)
    base = robot.base_pose(d)
    np.testing.assert_allclose(base[:3, 3], [0.4, -0.2, 0.0], atol=1e-12)
    np.testing.assert_allclose(base[:3, :3], Rotation.from_euler("z", 0.7).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(np.linalg.inv(base) @ robot.camera_pose_opencv(d, "left_foveal"), cam_in_base,
                               atol=1e-12)


def test_arm_head_and_platform_servos_track_targets(mj_model):
    d = mujoco.MjData(mj_model)
    targets = {"Shoulder_1_R": -0.8, "Elbow_R": -0.6, "Underarm_R": 0.5, "Wrist_1_L": 0.2,
               "Hip_Yaw": 0.3, "Neck_3_Yaw": -0.4, "Eye_Left": 0.25, "Cameras": -0.2,
               "X_Platform": 0.1, "Yaw_Platform": 0.2}
    for name, value in targets.items():
        d.ctrl[mj_model.actuator(name).id] = value
    _step(mj_model, d, 1.0)
    for name, value in targets.items():
        assert d.joint(name).qpos[0] == pytest.approx(value, abs=2e-3), name
    untouched = [n for n in robot.ARM_JOINTS["right"] if n not in targets]
    assert np.all(np.abs([d.joint(n).qpos[0] for n in untouched]) < 2e-3)


def test_hand_actuator_has_pressure_lag_then_reaches_target(mj_model):
    d = mujoco.MjData(mj_model)
    d.ctrl[mj_model.actuator("Index_R_J1").id] = 1.0
    _step(mj_model, d, 0.05)
    early = d.joint("Index_R_J1").qpos[0]
    assert 0.0 < early < 0.5  # the pressure builds up first
    _step(mj_model, d, 1.0)
    assert d.joint("Index_R_J1").qpos[0] == pytest.approx(1.0, abs=0.02)
    assert abs(d.joint("Index_R_J0").qpos[0]) < 0.02


def test_ring_and_pinkie_move_together(mj_model):
    d = mujoco.MjData(mj_model)
    d.ctrl[mj_model.actuator("Ring_Pinkie_L").id] = 0.9
    coupled = ("Ring_L_J0", "Ring_L_J1", "Pinkie_L_J0", "Pinkie_L_J1")
    for _ in range(10):
        _step(mj_model, d, 0.05)
        angles = [d.joint(j).qpos[0] for j in coupled]
        assert np.ptp(angles) < 0.01
    assert np.all(np.abs(np.array(angles) - 0.9) < 0.03)
    assert abs(d.joint("Middle_L_J0").qpos[0]) < 0.02


def test_hand_coupling_maps_between_actuators_and_joints(mj_model):
    targets = {"Ring_Pinkie_R": 0.7, "Index_R_J1": 0.3, "Hand_Palm_2_R": -0.2}
    angles = robot.hand_joint_angles("right", targets)
    assert angles == {"Ring_R_J0": 0.7, "Ring_R_J1": 0.7, "Pinkie_R_J0": 0.7, "Pinkie_R_J1": 0.7,
                      "Index_R_J1": 0.3, "Hand_Palm_2_R": -0.2}
    assert robot.hand_actuator_targets("right", angles) == pytest.approx(targets)
    mean = robot.hand_actuator_targets("left", {"Ring_L_J0": 0.2, "Pinkie_L_J1": 0.6})
    assert mean == pytest.approx({"Ring_Pinkie_L": 0.4})
    with pytest.raises(KeyError):
        robot.hand_joint_angles("right", {"Ring_Pinkie_L": 0.1})
    with pytest.raises(KeyError):
        robot.hand_actuator_targets("left", {"Elbow_L": 0.1})
    # The table agrees with the compiled model: each actuator drives the first joint it lists.
    for side in robot.SIDES:
        for name, pairs in robot.HAND_COUPLING[side].items():
            joint_id = mj_model.actuator_trnid[mj_model.actuator(name).id, 0]
            assert mj_model.joint(joint_id).name == pairs[0][0]
        hand = mj_model.body(robot.HAND_BODIES[side]).id
        for site in robot.FINGERTIP_SITES[side]:
            body = mj_model.site(site).bodyid[0]
            while body not in (hand, 0):
                body = mj_model.body_parentid[body]
            assert body == hand, site


def _robot_with_obstacle(geom_type: mujoco.mjtGeom, size, offset_in_hand) -> mujoco.MjModel:
    """The robot plus a static geom at a right-hand-frame offset (local z = the hand's y)."""
    zero = _zero_pose(robot.load_model())
    hand = zero.site("right_hand_frame")
    rotation = hand.xmat.reshape(3, 3)
    axes = np.column_stack([rotation[:, 0], -rotation[:, 2], rotation[:, 1]])
    x, y, z, w = Rotation.from_matrix(axes).as_quat()
    spec = robot.load_spec()
    body = spec.worldbody.add_body(name="obstacle", pos=hand.xpos + rotation @ np.asarray(offset_in_hand),
                                   quat=[w, x, y, z])
    body.add_geom(name="obstacle", type=geom_type, size=size)
    return spec.compile()


def test_hand_closes_around_cylinder_and_touch_sensors_respond():
    m = _robot_with_obstacle(mujoco.mjtGeom.mjGEOM_CYLINDER, [0.03, 0.06, 0], (-0.05, 0.02, 0.13))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert all(d.sensor(s).data[0] == 0 for s in robot.TOUCH_SENSORS["right"])
    for name in robot.HAND_ACTUATORS["right"]:
        if name != "Hand_Palm_2_R":
            d.ctrl[m.actuator(name).id] = np.pi / 2
    _step(m, d, 1.5)
    fingertips = robot.TOUCH_SENSORS["right"][:5]
    forces = np.array([d.sensor(s).data[0] for s in fingertips])
    assert np.all(forces > 0.5), dict(zip(fingertips, forces))
    # The cylinder stops the fingers well before their closed targets (compliant actuators)...
    for joint in ("Index_R_J0", "Middle_R_J0", "Ring_R_J0", "Thumb_R_J0"):
        assert d.joint(joint).qpos[0] < np.pi / 2 - 0.3, joint
    # ...pressing with at most their force limit; the left hand feels nothing.
    assert np.all(np.abs(d.actuator_force) <= m.actuator_forcerange[:, 1] + 1e-9)
    assert all(d.sensor(s).data[0] == 0 for s in robot.TOUCH_SENSORS["left"])


def test_hand_holds_a_free_cylinder_against_gravity():
    """Palm turned sideways (forearm rolled 90°): a free 0.5 kg cylinder stays in the closed hand."""
    roll = {"Underarm_R": np.pi / 2}
    zero = mujoco.MjData(base := robot.load_model())
    _set_joints(base, zero, roll)
    mujoco.mj_forward(base, zero)
    hand = zero.site("right_hand_frame")
    rotation = hand.xmat.reshape(3, 3)
    x, y, z, w = Rotation.from_matrix(np.column_stack([rotation[:, 0], -rotation[:, 2], rotation[:, 1]])).as_quat()
    spec = robot.load_spec()
    body = spec.worldbody.add_body(name="object_cylinder", pos=hand.xpos + rotation @ [-0.05, 0.02, 0.13],
                                   quat=[w, x, y, z])
    body.add_freejoint(name="object_cylinder")
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.03, 0.06, 0], mass=0.5)
    m = spec.compile()
    d = mujoco.MjData(m)
    _set_joints(m, d, roll)
    d.ctrl[m.actuator("Underarm_R").id] = roll["Underarm_R"]
    gravity = m.opt.gravity.copy()
    m.opt.gravity[:] = 0  # close the hand first, then let the object's weight act
    for name in robot.HAND_ACTUATORS["right"][:7]:
        d.ctrl[m.actuator(name).id] = np.pi / 2
    _step(m, d, 1.0)
    held_at = d.body("object_cylinder").xpos.copy()
    m.opt.gravity[:] = gravity
    _step(m, d, 1.0)
    settled_at = d.body("object_cylinder").xpos.copy()
    assert np.linalg.norm(settled_at - held_at) < 0.005
    _step(m, d, 1.0)
    assert np.linalg.norm(d.body("object_cylinder").xpos - settled_at) < 0.001  # no slipping


def test_palm_touch_sensor_feels_the_cupping_palm():
    m = _robot_with_obstacle(mujoco.mjtGeom.mjGEOM_SPHERE, [0.015, 0, 0], (-0.031, 0.04, 0.085))
    d = mujoco.MjData(m)
    d.ctrl[m.actuator("Hand_Palm_2_R").id] = 0.6
    _step(m, d, 1.0)
    touch = {s: d.sensor(s).data[0] for s in robot.TOUCH_SENSORS["right"]}
    assert touch["right_palm_touch"] > 1.0
    assert all(value == 0 for name, value in touch.items() if name != "right_palm_touch")
    assert d.joint("Hand_Palm_2_R").qpos[0] < 0.55


def test_wrist_force_torque_reads_hand_weight(mj_model):
    d = mujoco.MjData(mj_model)
    _set_joints(mj_model, d, {"Underarm_L": 0.7, "Wrist_2_L": 0.3})
    d.ctrl[mj_model.actuator("Underarm_L").id] = 0.7
    d.ctrl[mj_model.actuator("Wrist_2_L").id] = 0.3
    _step(mj_model, d, 0.6)
    gravity = -mj_model.opt.gravity
    for side in robot.SIDES:
        site = d.site(robot.FT_SITES[side])
        body = mj_model.site(robot.FT_SITES[side]).bodyid[0]
        mass_beyond = mj_model.body_subtreemass[body]
        assert 0.5 < mass_beyond < 1.5
        rotation = site.xmat.reshape(3, 3)
        force = rotation @ d.sensor(robot.FT_SENSORS[side][0]).data
        torque = rotation @ d.sensor(robot.FT_SENSORS[side][1]).data
        np.testing.assert_allclose(force, mass_beyond * gravity, rtol=0.02, atol=0.02 * mass_beyond * 9.81)
        lever = d.subtree_com[body] - site.xpos
        np.testing.assert_allclose(torque, np.cross(lever, mass_beyond * gravity), atol=0.01)


def test_head_imu_at_rest(mj_model):
    d = mujoco.MjData(mj_model)
    _step(mj_model, d, 0.3)
    assert d.ncon == 0  # the platform stands clear of the floor; no self-contacts
    np.testing.assert_allclose(d.sensor("head_imu_accel").data, [0, 0, 9.81], atol=0.05)
    np.testing.assert_allclose(d.sensor("head_imu_gyro").data, 0, atol=1e-3)
    # IMU axes: x forward (+y of the base), y left (-x), z up.
    quat = d.sensor("head_imu_quat").data
    w, x, y, z = quat
    axes = Rotation.from_quat([x, y, z, w]).as_matrix()
    np.testing.assert_allclose(axes, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=2e-3)


def test_markers_are_pure_red_and_robot_is_desaturated(mj_model):
    for side in robot.SIDES:
        geom = mj_model.geom(robot.MARKER_GEOMS[side])
        assert geom.size[0] == pytest.approx(robot.MARKER_RADIUS)
        np.testing.assert_array_equal(mj_model.mat_rgba[geom.matid[0]], [1, 0, 0, 1])
        assert geom.contype[0] == 0 and geom.conaffinity[0] == 0
    marker_materials = {mj_model.geom(robot.MARKER_GEOMS[side]).matid[0] for side in robot.SIDES}
    for g in range(mj_model.ngeom):
        matid = mj_model.geom_matid[g]
        if matid in marker_materials or matid < 0:
            continue
        rgb = mj_model.mat_rgba[matid, :3]
        assert rgb.max() - rgb.min() < 0.2, mj_model.geom(g).name


@pytest.mark.parametrize("camera, pixel, depth, radius", [
    ("left_wide", (412.3, 131.8), 0.9, 0.012),
    ("right_wide", (100.0, 400.0), 0.7, 0.010),
    ("left_foveal", (250.7, 330.2), 1.5, 0.006),
    ("right_foveal", (470.0, 95.0), 1.2, 0.005),
])
def test_camera_intrinsics_project_where_mujoco_renders(camera, pixel, depth, radius):
    """Back-project a pixel with K and the OpenCV pose, render a glowing ball there, find it."""
    gaze = {"Neck_3_Yaw": 0.1, "Neck_1_Pitch": 0.15, "Cameras": -0.1, "Eye_Left": 0.15, "Eye_Right": -0.1}
    base = robot.load_model()
    d0 = mujoco.MjData(base)
    _set_joints(base, d0, gaze)
    mujoco.mj_forward(base, d0)
    intrinsics = robot.camera_intrinsics(base, camera)
    pose = robot.camera_pose_opencv(d0, camera)
    point = pose[:3, :3] @ (np.linalg.solve(intrinsics, [*pixel, 1.0]) * depth) + pose[:3, 3]

    spec = robot.load_spec()
    spec.add_material(name="glow", rgba=[1, 1, 1, 1], emission=1.0)
    probe = spec.worldbody.add_body(name="probe", pos=point)
    probe.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0], material="glow",
                   contype=0, conaffinity=0, group=5)
    m = spec.compile()
    d = mujoco.MjData(m)
    _set_joints(m, d, gaze)
    mujoco.mj_forward(m, d)
    only_probe = mujoco.MjvOption()
    only_probe.geomgroup[:] = 0
    only_probe.geomgroup[5] = 1
    width, height = robot.CAMERA_RESOLUTION
    with mujoco.Renderer(m, height, width) as renderer:
        renderer.update_scene(d, camera=camera, scene_option=only_probe)
        image = renderer.render()
    rows, cols = np.nonzero(image.sum(axis=2) > 300)
    assert rows.size > 50
    assert abs(cols.mean() - pixel[0]) <= 0.5 and abs(rows.mean() - pixel[1]) <= 0.5
