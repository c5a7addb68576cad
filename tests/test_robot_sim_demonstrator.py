"""The demonstrator: a kinematic human hand driven by grasp.synth, in the simulator.

For every grasp type of Table 8.2 the hand's fingertip spheres touch the object's annotated
contacts at Tend; the object is lifted and put back; a running demonstration refuses another;
the hand scales; the ground truth exports to C3D with the §5.4 marker names."""

from __future__ import annotations

import threading

import services.robot_sim  # noqa: F401  (EGL before mujoco)

import numpy as np
import pytest

from bench.sim import fingertip_visibility
from grasp.humanhand import MARKER_NAMES
from grasp.synth import OPEN_HOLD_S
from grasp.objects import GRASP_TYPES
from services.robot_sim.c3d import read_markers_c3d
from services.robot_sim.simulator import SimConfig, SimInputError, Simulator, export_c3d

TOUCH_TOLERANCE_M = 0.0015


@pytest.fixture(scope="module")
def sim():
    simulator = Simulator(SimConfig(objects=("cylinder_medium",)))
    yield simulator
    simulator.close()


def _object_for(sim, grasp_type: str) -> str:
    for size in ("medium", "large", "small"):
        for object_id, obj in sim.catalog.items():
            if obj.size == size and grasp_type in obj.grasps:
                return object_id
    raise AssertionError(f"no catalog object is annotated for {grasp_type}")


def _start(sim, grasp_type: str, **kwargs) -> str:
    sim.reset()
    object_id = _object_for(sim, grasp_type)
    sim.spawn([object_id], sim.default_object_pose(object_id)[None])
    sim.demonstrate(grasp_type, object_id, **kwargs)
    return object_id


@pytest.mark.parametrize("grasp_type", GRASP_TYPES)
def test_fingertips_touch_the_annotated_contacts_at_tend(sim, grasp_type):
    _start(sim, grasp_type, seed=7)
    motion = sim.playback.motion
    sim.step(int(np.ceil(motion.phases.t_end * motion.rate_hz)) + 1)
    assert sim.gt_demonstrator().phase == "hold"
    tips = sim.data.geom_xpos[sim.hand.tip_geom_ids]  # where the rendered fingertip spheres are
    gap = np.linalg.norm(tips - motion.contacts_world, axis=1) - sim.hand.tip_radii
    involved = motion.involved
    assert np.all(np.abs(gap[involved]) < TOUCH_TOLERANCE_M), gap
    np.testing.assert_allclose(sim.gt_demonstrator().fingertips, tips, atol=1e-9)


def test_the_object_is_lifted_put_back_and_the_hand_leaves(sim):
    object_id = _start(sim, "heavy_power_wrap", seed=2)
    start = sim.object_pose(object_id)
    phases = sim.playback.motion.phases
    seen = set()
    lifted = 0.0
    while sim.playback is not None:
        sim.step()
        seen.add(sim.gt_demonstrator().phase)
        lifted = max(lifted, sim.object_pose(object_id)[2, 3] - start[2, 3])
    assert lifted > 0.04
    assert {"reach", "enclose", "hold", "lift", "put_back", "release", "return"} <= seen
    sim.step(50)
    np.testing.assert_allclose(sim.object_pose(object_id)[:3, 3], start[:3, 3], atol=0.003)
    assert not sim.gt_demonstrator().active
    assert sim.state()["demonstration"] is None
    assert sim.time_s >= phases.t_return


def test_a_running_demonstration_refuses_another_and_spawns_of_its_object(sim):
    object_id = _start(sim, "pinch")
    with pytest.raises(SimInputError, match="running"):
        sim.demonstrate("pinch", object_id)
    with pytest.raises(SimInputError, match="being demonstrated"):
        sim.spawn([object_id], sim.default_object_pose(object_id)[None])


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(grasp_type="no_grasp", object_id="cylinder_medium"), "not annotated"),
        (dict(grasp_type="pinch", object_id="teapot"), "unknown object"),
        (dict(grasp_type="pinch", object_id="box_small"), "not in the scene"),
        (dict(grasp_type="pinch", object_id="cylinder_medium", speed=9.0), "speed"),
        (dict(grasp_type="pinch", object_id="cylinder_medium", hand_scale=1.5), "hand_scale"),
    ],
)
def test_bad_demonstration_requests_are_refused(sim, kwargs, message):
    sim.reset()
    with pytest.raises(SimInputError, match=message):
        sim.demonstrate(**kwargs)
    assert sim.playback is None


def test_hand_scale_and_speed_shape_the_demonstration(sim):
    _start(sim, "tripod", hand_scale=1.15, speed=1.0, seed=3)
    slow_end = sim.playback.end_s
    palm = sim.model.geom_size[sim.model.geom("demo_hand").id].copy()
    _start(sim, "tripod", hand_scale=0.85, speed=2.0, seed=3)
    assert sim.playback.end_s < 0.7 * slow_end
    np.testing.assert_allclose(sim.model.geom_size[sim.model.geom("demo_hand").id] * 1.15 / 0.85, palm)


def test_demonstrator_is_visible_and_skin_coloured_in_the_wide_views(sim):
    """The open hand's palm at the start, once the robot looks at it; then, at Tend (the palm may
    be behind the object), every fingertip the ground truth calls visible."""
    _start(sim, "heavy_power_wrap", seed=1)
    motion = sim.playback.motion
    for t_s, look_at, palm in ((0.6 * OPEN_HOLD_S, motion.hand_pose[0], True),
                               (motion.phases.t_end, motion.grasp_pose, False)):
        sim.command(sim.gaze_command(look_at[:3, 3]))
        sim.step(int(round(t_s * 100)) - sim.tick)
        sim.camera_set()
        for points in sim.image_points():
            if points.kind != "wide":
                continue
            image = sim.render(f"{points.eye}_{points.kind}", noise=False)
            if palm:
                u, v = np.rint(points.hand_uv).astype(int)
                r, g, b = image[v, u].astype(int)
                assert r > g > b, (points.eye, image[v, u])  # skin: red > green > blue
            assert points.fingertips_visible.any()
            for (u, v), visible in zip(np.rint(points.fingertips_uv).astype(int), points.fingertips_visible):
                if visible:
                    r, g, b = image[v, u].astype(int)
                    assert r > g > b


def test_export_c3d_writes_the_motion_markers(sim, tmp_path):
    _start(sim, "prismatic_wrap", seed=4)
    motion = sim.playback.motion
    path = export_c3d(motion, tmp_path / "demo.c3d")
    markers, rate, labels = read_markers_c3d(path)
    assert labels == list(MARKER_NAMES)
    assert rate == pytest.approx(motion.rate_hz)
    np.testing.assert_allclose(markers, motion.markers, atol=1e-6)


def test_c3d_directory_gets_every_demonstration(tmp_path):
    sim = Simulator(SimConfig(objects=("sphere_medium",), c3d_dir=tmp_path))
    try:
        grasp_type = sim.catalog["sphere_medium"].grasp_types[0]
        detail = sim.demonstrate(grasp_type, "sphere_medium", seed=5)
        markers, _rate, labels = read_markers_c3d(detail["c3d"])
        assert labels == list(MARKER_NAMES) and len(markers) == sim.playback.ticks
    finally:
        sim.close()


def test_image_points_report_occluded_fingertips_as_invisible(sim):
    _start(sim, "pinch", seed=1)
    while sim.time_s < sim.playback.motion.phases.t_end:
        sim.step(4)
        sim.camera_set()
        before = {f"{p.eye}_{p.kind}": p for p in sim.image_points()}
        if any(p.fingertips_visible.any() for p in before.values()):
            break
    camera = max(before, key=lambda name: before[name].fingertips_visible.sum())
    assert before[camera].fingertips_visible.any()
    screen = sim.true_camera_pose(camera)
    screen[:3, 3] += 0.15 * screen[:3, 2]  # a box 15 cm in front of the lens
    screen[:3, :3] = np.eye(3)
    sim.spawn(["box_large"], screen[None], replace_others=False)
    after = {f"{p.eye}_{p.kind}": p for p in sim.image_points()}
    assert not after[camera].fingertips_visible.any()
    np.testing.assert_allclose(after[camera].fingertips_uv, before[camera].fingertips_uv)


@pytest.mark.parametrize("grasp_type", ["tripod", "heavy_power_wrap", "spherical_precision", "pinch"])
def test_the_robot_sees_the_palm_side_and_the_fingertips(sim, grasp_type):
    """Thesis §8.2: the open hand starts with its palm to the cameras, all five fingertips seen in
    both foveal views; with the gaze on the hand most fingertip-frames up to Tend are seen."""
    visibility = fingertip_visibility(sim, grasp_type, seed=4)
    assert visibility["open_all_visible_frac"] == 1.0
    assert visibility["visible_frac"] >= 0.75, visibility
    palm_normal = sim.playback.motion.hand_pose[0][:3, 0]
    to_eyes = sim.eye_midpoint() - sim.playback.motion.hand_pose[0][:3, 3]
    assert np.dot(palm_normal, to_eyes) / np.linalg.norm(to_eyes) > 0.95


def test_the_simulation_runs_on_while_a_demonstration_is_planned(sim):
    sim.reset()
    sim.spawn(["box_medium"], sim.default_object_pose("box_medium")[None])
    planned = threading.Event()
    planner = threading.Thread(target=lambda: (sim.demonstrate("tripod", "box_medium", seed=3), planned.set()))
    planner.start()
    steps = 0
    while not planned.is_set() and planner.is_alive():
        sim.step()
        steps += 1
    planner.join()
    assert planned.is_set() and sim.playback is not None and sim.playback.object_id == "box_medium"
    assert steps > 0
