"""The simulation core (no zenoh): ARMAR-IIIb, table, objects and demonstrator in one MuJoCo model.

:class:`Simulator` composes the scene with ``mujoco.MjSpec`` (the robot file of
``services/robot_sim/models`` plus :mod:`.scene` and :mod:`.demonstrator`), steps it one control
period at a time (:meth:`Simulator.step`: physics at ``physics_hz``, default 500 Hz, commands and
the demonstrator updated at ``control_hz``, 100 Hz), reads the sensors as proto messages, renders
all cameras with one ``mujoco.Renderer``, applies commands, injects errors and resets exactly.
Tests, benchmarks and the service (``python -m services.robot_sim``) all drive this class.
Importing it (through the ``services.robot_sim`` package) selects EGL rendering.

Frames: the world frame is the robot base frame at platform zero. Sensor messages use the
frames a real robot would (``base`` for camera poses, the sensor site for F/T); ground truth is in
``world``. Every public method is thread-safe (one re-entrant lock), so a service can answer
queries from zenoh threads while its main loop steps.
"""

from __future__ import annotations

import copy
import logging
import threading
from dataclasses import dataclass, field, replace
from pathlib import Path

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from grasp import objects as catalog_module
from grasp.synth import HumanGraspMotion, generate_demonstration
from proto import (
    CameraFrame,
    GtDemonstrator,
    GtImagePoints,
    GtObjects,
    GtRobotHand,
    Imu,
    JointCommand,
    JointState,
    Tactile,
    Wrench,
)
from services.robot_sim import c3d, scene
from services.robot_sim import model as robot
from services.robot_sim.actuation import CommandOutcome, CommandTable
from services.robot_sim.demonstrator import DemonstratorHand, Playback, add_demonstrator, build_playback
from services.robot_sim.gaze import GAZE_CAMERAS, look_at
from services.robot_sim.injection import ErrorLevels, ErrorModel
from services.robot_sim.layout import CAMERA_NAMES, RobotLayout

log = logging.getLogger("services.robot_sim")


def _mujoco_warning(message: str) -> None:
    log.warning("MuJoCo: %s", message)


mujoco.set_mju_user_warning(_mujoco_warning)
"""MuJoCo's warnings go to this log instead of a MUJOCO_LOG.TXT in the working directory."""

WORKSPACE_LOW = np.array([-3.0, -3.0, 0.0])
WORKSPACE_HIGH = np.array([3.0, 3.0, 2.5])
"""Spawn poses must lie in this box (world frame, metres)."""
MAX_SPAWN_PENETRATION_M = 0.003
"""A spawned object may not start deeper than this in the table, the robot or another object."""
RENDER_SLICES = 16
RENDER_STACKS = 8
"""Tessellation of spheres, capsules and cylinders: software rendering spends about a third less
per frame than with MuJoCo's 28 × 16, and a fingertip sphere stays round to within 2 % of its radius."""


_DIVERGENCE_WARNINGS = [int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADQVEL),
                        int(mujoco.mjtWarning.mjWARN_BADQACC)]


FOVEAL_MODES = ("always", "demonstrating")
MAX_PLANNING_MOTION_M = 0.005
"""How far the object may move while a demonstration is planned (it settles; a spawn moves it more)."""
REUSE_TOLERANCE = 1e-5
"""Largest motion (m) of the surface of a geom in view, and of the camera (its position, m, plus its
rotation matrix entries, per metre of depth), for which :meth:`Simulator.render` reuses the
camera's last image: under 0.03 px in the foveal cameras at half a metre."""
_VISIBILITY_OFFSETS = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0]])
"""Camera-frame offsets (in units of 0.6 fingertip radius) of the visibility rays' targets."""


@dataclass(frozen=True)
class _View:
    """What a camera image depends on: the camera pose (world), which geoms are in view, and their
    poses, sizes and colours (and bounding radii, to bound how far a rotation moves their surface)."""

    camera_pose: np.ndarray
    visible: np.ndarray
    xpos: np.ndarray
    xmat: np.ndarray
    size: np.ndarray
    rgba: np.ndarray
    rbound: np.ndarray

    def same_image(self, other: "_View") -> bool:
        """True when ``other`` would render as this view: the same geoms, sizes and colours, and
        neither the camera (per metre of depth) nor any geom's surface moved by more than
        REUSE_TOLERANCE."""
        if not (np.array_equal(self.visible, other.visible) and np.array_equal(self.size, other.size)
                and np.array_equal(self.rgba, other.rgba)):
            return False
        camera = np.abs(self.camera_pose[:3] - other.camera_pose[:3]).max()
        geoms = np.abs(self.xpos - other.xpos).max(axis=1, initial=0.0) \
            + np.abs(self.xmat - other.xmat).max(axis=1, initial=0.0) * self.rbound
        return bool(camera <= REUSE_TOLERANCE and geoms.max(initial=0.0) <= REUSE_TOLERANCE)


class SimInputError(ValueError):
    """A query or command the simulator refuses, with the reason (becomes SimReply.error)."""


@dataclass(frozen=True)
class SimConfig:
    """Rates (Hz), image size, cameras rendered, initial objects and error levels."""

    physics_hz: float = 500.0
    control_hz: float = 100.0
    camera_hz: float = 25.0
    width: int = 640
    height: int = 480
    cameras: tuple[str, ...] = CAMERA_NAMES
    objects: tuple[str, ...] = ("cylinder_medium",)
    errors: ErrorLevels = field(default_factory=ErrorLevels)
    c3d_dir: Path | None = None
    foveal: str = "always"
    """``always``, or ``demonstrating``: render the foveal cameras only while the demonstrator
    acts (they serve fingertip tracking), halving the rendering cost otherwise."""

    def __post_init__(self) -> None:
        if self.foveal not in FOVEAL_MODES:
            raise ValueError(f"foveal must be one of {list(FOVEAL_MODES)}, got {self.foveal!r}")
        substeps = self.physics_hz / self.control_hz
        per_set = self.control_hz / self.camera_hz
        if self.physics_hz < 500 or abs(substeps - round(substeps)) > 1e-9:
            raise ValueError("physics_hz must be ≥ 500 and a whole multiple of control_hz")
        if self.camera_hz <= 0 or abs(per_set - round(per_set)) > 1e-9:
            raise ValueError("control_hz must be a whole multiple of camera_hz")
        unknown = set(self.cameras) - set(CAMERA_NAMES)
        if unknown:
            raise ValueError(f"unknown cameras {sorted(unknown)}; known: {list(CAMERA_NAMES)}")
        if not (16 <= self.width <= 4096 and 16 <= self.height <= 4096):
            raise ValueError("image size must be within 16..4096 pixels")


def _pose_to_qpos(pose: np.ndarray) -> np.ndarray:
    quat_xyzw = Rotation.from_matrix(pose[:3, :3]).as_quat()
    return np.concatenate([pose[:3, 3], np.roll(quat_xyzw, 1)])


def _body_pose(data: mujoco.MjData, body_id: int) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = data.xmat[body_id].reshape(3, 3)
    pose[:3, 3] = data.xpos[body_id]
    return pose


def _site_pose(data: mujoco.MjData, site_id: int) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = data.site_xmat[site_id].reshape(3, 3)
    pose[:3, 3] = data.site_xpos[site_id]
    return pose


def check_pose(pose: np.ndarray, what: str = "pose") -> np.ndarray:
    """Validate a 4×4 rigid transform inside the workspace; raise SimInputError."""
    pose = np.asarray(pose, float)
    if pose.shape != (4, 4) or not np.isfinite(pose).all():
        raise SimInputError(f"{what} must be a finite 4×4 matrix")
    rotation = pose[:3, :3]
    if np.abs(rotation @ rotation.T - np.eye(3)).max() > 1e-6 or np.linalg.det(rotation) < 0:
        raise SimInputError(f"{what}: the rotation part is not a proper rotation matrix")
    if np.abs(pose[3] - [0, 0, 0, 1]).max() > 1e-9:
        raise SimInputError(f"{what}: the last row must be (0, 0, 0, 1)")
    if np.any(pose[:3, 3] < WORKSPACE_LOW) or np.any(pose[:3, 3] > WORKSPACE_HIGH):
        raise SimInputError(f"{what}: position {pose[:3, 3].round(3).tolist()} is outside the workspace "
                            f"{WORKSPACE_LOW.tolist()}..{WORKSPACE_HIGH.tolist()} m")
    return pose


class Simulator:
    """ARMAR-IIIb, table, catalog objects and the demonstrator hand in MuJoCo (see module docstring).

    ``playback`` is the running demonstration (None when idle; its ``motion`` is the
    HumanGraspMotion) and ``last_demonstration`` the one that ended last, e.g. for
    :func:`export_c3d`.
    """

    def __init__(self, config: SimConfig | None = None, robot_spec: mujoco.MjSpec | None = None):
        self.config = config or SimConfig()
        self.lock = threading.RLock()
        self.catalog = catalog_module.catalog()
        unknown = [o for o in self.config.objects if o not in self.catalog]
        if unknown:
            raise ValueError(f"unknown objects {unknown}; known: {sorted(self.catalog)}")
        spec = robot_spec if robot_spec is not None else robot.load_spec()
        spec.option.timestep = 1.0 / self.config.physics_hz
        spec.visual.quality.offsamples = 0
        spec.visual.quality.shadowsize = 0
        spec.visual.quality.numslices = RENDER_SLICES
        spec.visual.quality.numstacks = RENDER_STACKS
        spec.visual.global_.offwidth = max(self.config.width, 640)
        spec.visual.global_.offheight = max(self.config.height, 480)
        scene.add_environment(spec)
        self.object_ids = list(self.catalog)
        for i, object_id in enumerate(self.object_ids):
            scene.add_object(spec, i, self.catalog[object_id])
        add_demonstrator(spec)
        scene.add_floor_last(spec)
        self.spec = spec
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.layout = RobotLayout(self.model)
        self.hand = DemonstratorHand(self.model)
        self.substeps = int(round(self.config.physics_hz / self.config.control_hz))
        self.ticks_per_camera_set = int(round(self.config.control_hz / self.config.camera_hz))
        self.tick_ns = int(round(1e9 / self.config.control_hz))
        self._object_body = {o: self.model.body(scene.OBJECT_BODY_PREFIX + o).id for o in self.object_ids}
        self._object_qpos = {
            o: self.model.jnt_qposadr[self.model.joint(scene.OBJECT_BODY_PREFIX + o).id] for o in self.object_ids
        }
        self._object_dof = {
            o: self.model.jnt_dofadr[self.model.joint(scene.OBJECT_BODY_PREFIX + o).id] for o in self.object_ids
        }
        self._object_geom = {o: self.model.geom(scene.OBJECT_BODY_PREFIX + o).id for o in self.object_ids}
        self._geom_object = {g: o for o, g in self._object_geom.items()}
        self._initial_errors = self.config.errors
        self.layout.apply_home(self.model, self.data)
        for name, value in look_at(self.model, self.data.qpos, scene.GAZE_HOME).items():
            self.data.qpos[self.model.jnt_qposadr[self.model.joint(name).id]] = value
        mujoco.mj_forward(self.model, self.data)
        self.commands = CommandTable(
            self.layout.command_names,
            self.layout.command_lower,
            self.layout.command_upper,
            self.layout.command_positions(self.data),
            aliases=self.layout.command_aliases,
        )
        self._renderer: mujoco.Renderer | None = None
        self._last_image: dict[str, tuple[_View, np.ndarray]] = {}
        self.render_stats = {"drawn": 0, "reused": 0}
        """Camera images drawn by the renderer and reused unchanged (:meth:`render`)."""
        self._set_cameras: tuple[str, ...] = self.config.cameras
        self.instabilities = 0
        self._belief = mujoco.MjData(self.model)
        self._state_reset(self._initial_errors)
        for i, object_id in enumerate(self.config.objects):
            self._place(object_id, self.default_object_pose(object_id, i))
        mujoco.mj_forward(self.model, self.data)
        self._initial_data = copy.copy(self.data)
        self._initial_in_scene = set(self.in_scene)

    # ------------------------------------------------------------------ state and time
    def _state_reset(self, levels: ErrorLevels) -> None:
        self.errors = ErrorModel(levels, self.layout.joint_names, self.config.cameras)
        self.tick = 0
        self.camera_set_seq = 0
        self.in_scene: set[str] = set()
        self.playback: Playback | None = None
        self._shown_tick = 0
        """The playback sample last applied to the demonstrator: what the scene shows."""
        self.last_demonstration: Playback | None = None
        self._readings: np.ndarray | None = None
        self.commands.reset()
        self.hand.set_scale(self.model, 1.0)

    @property
    def stamp_ns(self) -> int:
        """Simulation time of the current state, integer nanoseconds."""
        return self.tick * self.tick_ns

    @property
    def time_s(self) -> float:
        return self.tick * self.tick_ns * 1e-9

    def camera_due(self) -> bool:
        """True when the current tick is a camera exposure (every control_hz / camera_hz ticks)."""
        return self.tick % self.ticks_per_camera_set == 0

    def reset(self, seed: int | None = None) -> None:
        """Restore the initial state exactly (qpos, qvel, actuator state, objects, errors, counters).

        With ``seed`` the error draws and noise streams are re-seeded with it; without, with the
        initial seed.
        """
        try:
            levels = self._initial_errors if seed is None else replace(self._initial_errors, seed=seed)
        except ValueError as exc:
            raise SimInputError(f"reset: {exc}") from None
        with self.lock:
            mujoco.mj_copyData(self.data, self.model, self._initial_data)
            self._state_reset(levels)
            self.in_scene = set(self._initial_in_scene)
            for object_id in self.object_ids:
                self.model.body_gravcomp[self._object_body[object_id]] = 0.0 if object_id in self.in_scene else 1.0
            self.hand.park(self.data)
            mujoco.mj_forward(self.model, self.data)

    # ------------------------------------------------------------------ stepping
    def step(self, ticks: int = 1) -> None:
        """Advance ``ticks`` control periods: apply commands and the demonstrator, step physics."""
        for _ in range(ticks):
            with self.lock:
                now = self.time_s
                self.data.ctrl[self.layout.actuator_ids] = self.commands.targets(now)
                self._drive_demonstrator(now)
                for _ in range(self.substeps):
                    mujoco.mj_step(self.model, self.data)
                if self._diverged():
                    continue
                mujoco.mj_forward(self.model, self.data)
                self.tick += 1
                self._readings = None
                if self.playback is not None and self.playback.finished(self.time_s):
                    self._end_demonstration()

    def _diverged(self) -> bool:
        """True (after restoring the initial state) if MuJoCo found a bad position, velocity or
        acceleration during the last steps; MuJoCo itself then resets to the zero pose, which no
        robot would do. Counted in ``state()["instabilities"]`` and logged."""
        if not self.data.warning.number[_DIVERGENCE_WARNINGS].any():
            return False
        self.instabilities += 1
        log.error("the simulation diverged at %.3f s (bad qpos/qvel/qacc); restoring the initial state", self.time_s)
        self.reset()
        return True

    def _drive_demonstrator(self, now: float) -> None:
        playback = self.playback
        if playback is None:
            return
        k = playback.tick_at(now)
        self._shown_tick = k
        self.hand.pose(self.data, playback.segment_pos[k], playback.segment_quat[k])
        body = self._object_body[playback.object_id]
        if playback.carried[k]:
            self.model.body_gravcomp[body] = 1.0
            adr, dof = self._object_qpos[playback.object_id], self._object_dof[playback.object_id]
            self.data.qpos[adr : adr + 7] = playback.object_qpos[k]
            self.data.qvel[dof : dof + 6] = playback.object_qvel[k]
        elif self.model.body_gravcomp[body] != 0.0:
            self._release(playback.object_id)

    def _release(self, object_id: str) -> None:
        dof = self._object_dof[object_id]
        self.data.qvel[dof : dof + 6] = 0.0
        self.model.body_gravcomp[self._object_body[object_id]] = 0.0

    def _end_demonstration(self) -> None:
        self._release(self.playback.object_id)
        self.last_demonstration = self.playback
        self.playback = None
        self.hand.park(self.data)

    # ------------------------------------------------------------------ commands
    def command(self, command: JointCommand) -> CommandOutcome:
        """Take a JointCommand; its targets apply from the next step (latest command per joint wins)."""
        return self.commands.submit(command, self.time_s)

    def gaze_command(self, point_base: np.ndarray, source: str = "gaze") -> JointCommand:
        """A JointCommand turning head and eyes so both foveal cameras look at ``point_base``
        (robot base frame), solved on the current posture (a convenience for tests and tools)."""
        with self.lock:
            point = np.asarray(point_base, float)
            if point.shape != (3,) or not np.isfinite(point).all():
                raise SimInputError("the gaze point must be three finite coordinates")
            world = robot.base_pose(self.data) @ np.append(point, 1.0)
            targets = look_at(self.model, self.data.qpos, world[:3])
            return JointCommand(stamp_ns=self.stamp_ns, source=source, names=list(targets),
                                position=np.array(list(targets.values())))

    # ------------------------------------------------------------------ sensors
    def _joint_readings(self) -> np.ndarray:
        if self._readings is None:
            self._readings = self.errors.joint_readings(self.data.qpos[self.layout.joint_qpos])
        return self._readings

    def joint_state(self) -> JointState:
        """Encoders of every robot joint (offsets and noise applied), then the hand actuators."""
        with self.lock:
            layout = self.layout
            position = np.concatenate([self._joint_readings(), self.data.actuator_length[layout.hand_actuator_ids]])
            velocity = np.concatenate(
                [self.data.qvel[layout.joint_dof], self.data.actuator_velocity[layout.hand_actuator_ids]]
            )
            effort = np.concatenate(
                [self.data.qfrc_actuator[layout.joint_dof], self.data.actuator_force[layout.hand_actuator_ids]]
            )
            return JointState(
                stamp_ns=self.stamp_ns, frame="joints", names=layout.joint_names + layout.hand_actuator_names,
                position=position, velocity=velocity, effort=effort,
            )

    def wrenches(self) -> list[Wrench]:
        """Wrist F/T readings (N, N·m) in each sensor's site frame, with F/T noise."""
        with self.lock:
            out = []
            for side, (force_adr, torque_adr, site) in self.layout.ft.items():
                out.append(Wrench(
                    stamp_ns=self.stamp_ns, frame=site, side=side,
                    force=self.errors.ft_reading(self.data.sensordata[force_adr : force_adr + 3].copy()),
                    torque=self.errors.ft_reading(self.data.sensordata[torque_adr : torque_adr + 3].copy()),
                ))
            return out

    def tactile(self) -> list[Tactile]:
        """Touch sensor forces (N) per hand: five fingertips and the palm."""
        with self.lock:
            return [
                Tactile(stamp_ns=self.stamp_ns, frame=side, side=side, sensors=list(names),
                        force=self.errors.ft_reading(self.data.sensordata[adrs].copy()).clip(min=0.0))
                for side, (names, adrs) in self.layout.touch.items()
            ]

    def imu(self) -> Imu:
        """Head IMU: orientation of its frame in the world, angular velocity and acceleration (sensor frame)."""
        with self.lock:
            imu = self.layout.imu
            return Imu(
                stamp_ns=self.stamp_ns, frame=imu.site_name,
                orientation=self.data.sensordata[imu.orientation : imu.orientation + 4].copy(),
                angular_velocity=self.data.sensordata[imu.gyro : imu.gyro + 3].copy(),
                linear_acceleration=self.data.sensordata[imu.accelerometer : imu.accelerometer + 3].copy(),
            )

    # ------------------------------------------------------------------ cameras
    def intrinsics(self, camera: str) -> np.ndarray:
        """3×3 pinhole matrix K of a camera at the configured image size (OpenCV pixel convention)."""
        return robot.camera_intrinsics(self.model, camera, self.config.width, self.config.height)

    def true_camera_pose(self, camera: str) -> np.ndarray:
        """Camera → world, OpenCV axes, from the true state."""
        return robot.camera_pose_opencv(self.data, camera)

    def believed_camera_poses(self) -> dict[str, np.ndarray]:
        """Camera → robot base (OpenCV axes) as the robot computes it: encoder readings through
        head kinematics, with the injected extrinsic error (a rigid error of the head shared by the
        cameras plus a small per-camera part, :meth:`ErrorModel.believed_camera_poses`)."""
        with self.lock:
            belief = self._belief
            belief.qpos[:] = self.data.qpos
            belief.qpos[self.layout.joint_qpos] = self._joint_readings()
            mujoco.mj_kinematics(self.model, belief)
            mujoco.mj_camlight(self.model, belief)
            base_world = np.linalg.inv(robot.base_pose(belief))
            return self.errors.believed_camera_poses(
                {name: base_world @ robot.camera_pose_opencv(belief, name) for name in self.config.cameras})

    def renderer(self) -> mujoco.Renderer:
        """The one Renderer all cameras share (created on first use; shadows, reflections, skybox off)."""
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, self.config.height, self.config.width)
            flags = self._renderer.scene.flags
            for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
                         mujoco.mjtRndFlag.mjRND_SKYBOX, mujoco.mjtRndFlag.mjRND_FOG, mujoco.mjtRndFlag.mjRND_HAZE):
                flags[flag] = 0
        return self._renderer

    def render(self, camera: str, noise: bool = True, reuse: bool = True) -> np.ndarray:
        """One RGB image (height, width, 3) uint8 from ``camera`` of the current state.

        Geoms whose bounding sphere lies wholly outside the camera's view are left out of the
        scene (MuJoCo draws every geom otherwise): the image is the same, about 7 % faster.
        An image depends on nothing but the camera pose and the poses, sizes and colours of the
        geoms in view (no shadows, reflections or textures), so when none of these moved by more
        than REUSE_TOLERANCE since the camera's last drawn image (a still head looking at a still
        scene; the servoed joints and resting objects still tremble by micrometres) that image is
        used again instead of drawn anew (``render_stats``; ``reuse=False`` always draws); the
        image noise is always fresh.
        """
        with self.lock:
            visible = self._in_view(camera)
            view = _View(self.true_camera_pose(camera), visible, self.data.geom_xpos[visible].copy(),
                         self.data.geom_xmat[visible].copy(), self.model.geom_size[visible].copy(),
                         self.model.geom_rgba[visible].copy(), self.model.geom_rbound[visible].copy())
            last = self._last_image.get(camera)
            if reuse and last is not None and last[0].same_image(view):
                self.render_stats["reused"] += 1
                image = last[1]
            else:
                image = self._draw(camera, visible)
                self._last_image[camera] = (view, image)
                self.render_stats["drawn"] += 1
            out = self.errors.noisy_image(image) if noise else image
            return out.copy() if out is image else out  # never hand out the kept image itself

    def _draw(self, camera: str, visible: np.ndarray) -> np.ndarray:
        renderer = self.renderer()
        alpha = self.model.geom_rgba[:, 3].copy()
        self.model.geom_rgba[~visible, 3] = 0.0
        try:
            renderer.update_scene(self.data, camera=camera)
        finally:
            self.model.geom_rgba[:, 3] = alpha
        return renderer.render()

    def _in_view(self, camera: str) -> np.ndarray:
        """Per geom: may it be seen by ``camera`` (bounding sphere not outside a frustum side)?"""
        pose = self.true_camera_pose(camera)
        p = (self.data.geom_xpos - pose[:3, 3]) @ pose[:3, :3]
        radius = self.model.geom_rbound
        tan_y = np.tan(np.deg2rad(self.model.cam_fovy[self.model.camera(camera).id]) / 2)
        tan_x = tan_y * self.config.width / self.config.height
        visible = p[:, 2] > -radius
        for tangent, lateral in ((tan_x, p[:, 0]), (tan_y, p[:, 1])):
            norm = np.hypot(1.0, tangent)
            visible &= (tangent * p[:, 2] - lateral) / norm > -radius
            visible &= (tangent * p[:, 2] + lateral) / norm > -radius
        return visible | (radius <= 0) | (self.model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)

    def active_cameras(self) -> tuple[str, ...]:
        """The cameras of the next set: all configured ones, or, with ``foveal="demonstrating"``,
        the foveal ones only while a demonstration runs."""
        if self.config.foveal == "demonstrating" and self.playback is None:
            return tuple(c for c in self.config.cameras if not c.endswith("_foveal"))
        return self.config.cameras

    def camera_set(self) -> list[CameraFrame]:
        """Render the active cameras; all frames share ``set_seq`` and the stamp."""
        with self.lock:
            poses = self.believed_camera_poses()
            frames = []
            self._set_cameras = self.active_cameras()
            for name in self._set_cameras:
                eye, kind = name.split("_")
                frames.append(CameraFrame(
                    stamp_ns=self.stamp_ns, frame="base", eye=eye, kind=kind, set_seq=self.camera_set_seq,
                    image=self.render(name), K=self.intrinsics(name), T_base_cam=poses[name],
                ))
            self.camera_set_seq += 1
            return frames

    def project(self, camera: str, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (N, 2) of world points through the TRUE camera pose and intrinsics, and depth (N,)."""
        pose = self.true_camera_pose(camera)
        p_cam = (np.asarray(points_world, float) - pose[:3, 3]) @ pose[:3, :3]
        uvw = p_cam @ self.intrinsics(camera).T
        depth = p_cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = uvw[:, :2] / np.where(np.abs(depth) > 1e-9, depth, np.nan)[:, None]
        return uv, depth

    def _visible(self, camera: str, points: np.ndarray, uv: np.ndarray, depth: np.ndarray,
                 own_geoms: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """In the image, in front of the camera and not occluded.

        A fingertip sphere counts as seen when most of five rays from the camera centre, to its
        centre and to four points at 0.6 radius around it across the view, reach the
        fingertip itself (one of its ``own_geoms`` (N, k): its sphere or distal phalanx) or
        nothing closer than its surface. All rays of a camera go in one ``mj_multiRay``.
        """
        w, h = self.config.width, self.config.height
        inside = (depth > 0) & np.isfinite(uv).all(axis=1)
        inside &= (uv[:, 0] >= -0.5) & (uv[:, 0] < w - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] < h - 0.5)
        visible = np.zeros(len(points), bool)
        index = np.flatnonzero(inside)
        if not len(index):
            return visible
        pose = self.true_camera_pose(camera)
        origin = pose[:3, 3]
        offsets = _VISIBILITY_OFFSETS @ pose[:3, :3].T
        targets = points[index, None] + 0.6 * radius[index, None, None] * offsets          # (n, 5, 3)
        directions = (targets - origin).reshape(-1, 3)
        distances = np.linalg.norm(directions, axis=1)
        geoms = np.zeros(len(directions), np.int32)
        hits = np.zeros(len(directions))
        mujoco.mj_multiRay(self.model, self.data, origin, (directions / distances[:, None]).ravel(), None,
                           True, -1, geoms, hits, None, len(directions), float(distances.max() + 1.0))
        shape = targets.shape[:2]
        geoms, hits, distances = geoms.reshape(shape), hits.reshape(shape), distances.reshape(shape)
        own = (geoms[:, :, None] == own_geoms[index, None, :]).any(axis=2)
        seen = (hits < 0) | own | (hits >= distances - radius[index, None] - 1e-4)
        visible[index] = seen.sum(axis=1) * 2 > shape[1]
        return visible

    def image_points(self) -> list[GtImagePoints]:
        """Ground-truth pixels of the demonstrator's fingertips and palm and the right wrist marker, per
        camera of the set just rendered (same ``set_seq``); from the TRUE camera poses."""
        with self.lock:
            fingertips, hand_pose = self._demonstrator_truth()
            marker = self.data.site_xpos[self.layout.hands["right"].marker_site]
            out = []
            tip_geoms = np.column_stack([self.hand.tip_geom_ids, self.hand.distal_geom_ids])
            for name in self._set_cameras:
                eye, kind = name.split("_")
                uv, depth = self.project(name, np.vstack([fingertips, hand_pose[:3, 3], marker]))
                visible = self._visible(name, fingertips, uv[:5], depth[:5], tip_geoms, self.hand.tip_radii)
                if self.playback is None:
                    visible[:] = False
                out.append(GtImagePoints(
                    stamp_ns=self.stamp_ns, frame=name, eye=eye, kind=kind, set_seq=self.camera_set_seq - 1,
                    fingertips_uv=np.nan_to_num(uv[:5], nan=-1.0, posinf=-1.0, neginf=-1.0),
                    fingertips_visible=visible,
                    hand_uv=np.nan_to_num(uv[5], nan=-1.0, posinf=-1.0, neginf=-1.0),
                    marker_uv=np.nan_to_num(uv[6], nan=-1.0, posinf=-1.0, neginf=-1.0),
                ))
            return out

    # ------------------------------------------------------------------ ground truth
    def _demonstrator_truth(self) -> tuple[np.ndarray, np.ndarray]:
        """World fingertips (5, 3) and hand pose (4, 4) of the demonstrator now."""
        if self.playback is None:
            parked = _body_pose(self.data, self.hand.hand_body_id)
            return np.tile(parked[:3, 3], (5, 1)), parked
        k = self._shown_tick  # the sample the scene shows (driven before the last step), not the next one
        return self.playback.fingertips[k], self.playback.hand_pose[k]

    def gt_demonstrator(self) -> GtDemonstrator:
        with self.lock:
            fingertips, hand_pose = self._demonstrator_truth()
            playback = self.playback
            return GtDemonstrator(
                stamp_ns=self.stamp_ns, frame="world", active=playback is not None,
                phase=playback.phase[self._shown_tick] if playback else "idle",
                grasp_type=playback.grasp_type if playback else "",
                object_id=playback.object_id if playback else "",
                hand_pose=hand_pose, fingertips=fingertips,
            )

    def object_pose(self, object_id: str) -> np.ndarray:
        """True world pose of a catalog object (parked objects included)."""
        return _body_pose(self.data, self._object_body[object_id])

    def gt_objects(self) -> GtObjects:
        with self.lock:
            ids = [o for o in self.object_ids if o in self.in_scene]
            poses = np.array([self.object_pose(o) for o in ids]).reshape(-1, 4, 4)
            return GtObjects(stamp_ns=self.stamp_ns, frame="world", object_ids=ids, poses=poses)

    def contacts(self, side: str) -> list[str]:
        """``link:object`` for every contact between a robot hand link and an object."""
        if self.data.ncon == 0:
            return []
        hand_bodies = self.layout.hands[side].bodies
        pairs = self.data.contact.geom[: self.data.ncon]
        found = set()
        for own, other in np.concatenate([pairs, pairs[:, ::-1]]):
            if int(other) in self._geom_object and int(self.model.geom_bodyid[own]) in hand_bodies:
                found.add(f"{self.model.body(int(self.model.geom_bodyid[own])).name}:{self._geom_object[int(other)]}")
        return sorted(found)

    def gt_robot_hands(self) -> list[GtRobotHand]:
        with self.lock:
            out = []
            for side, hand in self.layout.hands.items():
                out.append(GtRobotHand(
                    stamp_ns=self.stamp_ns, frame="world", side=side,
                    pose=_site_pose(self.data, hand.frame_site),
                    fingertips=self.data.site_xpos[hand.fingertip_sites].copy(),
                    marker=self.data.site_xpos[hand.marker_site].copy(),
                    contacts=self.contacts(side),
                ))
            return out

    # ------------------------------------------------------------------ objects
    def default_object_pose(self, object_id: str, slot: int = 0) -> np.ndarray:
        """Upright on the table at the default place, shifted 0.16 m to the left per ``slot``."""
        obj = self.catalog[object_id]
        pose = np.eye(4)
        pose[:3, 3] = scene.OBJECT_PLACE + [-0.16 * slot, 0.0, obj.rest_height]
        return pose

    def _set_pose(self, object_id: str, pose: np.ndarray) -> None:
        adr, dof = self._object_qpos[object_id], self._object_dof[object_id]
        self.data.qpos[adr : adr + 7] = _pose_to_qpos(pose)
        self.data.qvel[dof : dof + 6] = 0.0

    def _place(self, object_id: str, pose: np.ndarray) -> None:
        self._set_pose(object_id, pose)
        self.model.body_gravcomp[self._object_body[object_id]] = 0.0
        self.in_scene.add(object_id)

    def _park(self, object_id: str) -> None:
        pose = np.eye(4)
        pose[:3, 3] = scene.park_position(self.object_ids.index(object_id))
        self._set_pose(object_id, pose)
        self.model.body_gravcomp[self._object_body[object_id]] = 1.0
        self.in_scene.discard(object_id)

    def spawn(self, object_ids: list[str], poses: np.ndarray, replace_others: bool = True) -> dict:
        """Place catalog objects at world poses (moving those already there); ``replace_others`` parks the rest."""
        with self.lock:
            object_ids = list(object_ids)
            poses = np.asarray(poses, float).reshape(-1, 4, 4) if len(object_ids) else np.zeros((0, 4, 4))
            if len(poses) != len(object_ids):
                raise SimInputError(f"{len(object_ids)} object ids but {len(poses)} poses")
            if len(set(object_ids)) != len(object_ids):
                raise SimInputError("an object id is given twice")
            unknown = [o for o in object_ids if o not in self.catalog]
            if unknown:
                raise SimInputError(f"unknown object ids {unknown}; known: {sorted(self.catalog)}")
            for object_id, pose in zip(object_ids, poses):
                check_pose(pose, f"pose of {object_id}")
            busy = self.playback.object_id if self.playback is not None else None
            touched = set(object_ids) | (set(self.in_scene) - set(object_ids) if replace_others else set())
            if busy in touched:
                raise SimInputError(f"{busy} is being demonstrated on; wait until the demonstration ends")
            saved = (self.data.qpos.copy(), self.data.qvel.copy(), self.model.body_gravcomp.copy(), set(self.in_scene))
            if replace_others:
                for object_id in sorted(self.in_scene - set(object_ids)):
                    self._park(object_id)
            for object_id, pose in zip(object_ids, poses):
                self._place(object_id, pose)
            mujoco.mj_forward(self.model, self.data)
            overlap = self._penetration(set(object_ids))
            if overlap:
                self.data.qpos[:], self.data.qvel[:], self.model.body_gravcomp[:], self.in_scene = saved
                mujoco.mj_forward(self.model, self.data)
                raise SimInputError(f"{overlap[0]} would sink {overlap[2] * 1000:.0f} mm into {overlap[1]}; "
                                    "choose a free pose")
            return {"in_scene": sorted(self.in_scene)}

    def _penetration(self, object_ids: set[str]) -> tuple[str, str, float] | None:
        """The deepest contact of one of ``object_ids`` deeper than :data:`MAX_SPAWN_PENETRATION_M`:
        (object, what it sinks into, depth in m), or None."""
        worst = None
        for contact in self.data.contact[: self.data.ncon]:
            for own, other in ((contact.geom1, contact.geom2), (contact.geom2, contact.geom1)):
                object_id = self._geom_object.get(int(own))
                depth = -float(contact.dist)
                if object_id in object_ids and depth > MAX_SPAWN_PENETRATION_M and (worst is None or depth > worst[2]):
                    worst = (object_id, self.model.geom(int(other)).name or f"geom {int(other)}", depth)
        return worst

    # ------------------------------------------------------------------ demonstrations
    def _refuse_while_demonstrating(self) -> None:
        if self.playback is not None:
            raise SimInputError(f"a demonstration ({self.playback.grasp_type} on {self.playback.object_id}) "
                                "is running; wait until it ends")

    def eye_midpoint(self) -> np.ndarray:
        """World midpoint of the two foveal cameras now."""
        return np.mean([self.true_camera_pose(c)[:3, 3] for c in GAZE_CAMERAS], axis=0)

    def demonstrate(self, grasp_type: str, object_id: str, speed: float = 1.0, hand_scale: float = 1.0,
                    seed: int = 0) -> dict:
        """Start a demonstration on an object in the scene; refused while one runs. The hand first
        shows the robot's eyes its open palm (the tracker's initialisation, thesis §8.2), and the
        grasp is turned to show them most fingertips (``generate_demonstration``'s
        ``open_hand_start`` and ``viewpoint``). The motion is planned outside the simulator's lock
        (it may take a second), so the simulation runs on meanwhile."""
        with self.lock:
            self._refuse_while_demonstrating()
            if object_id not in self.catalog:
                raise SimInputError(f"unknown object id {object_id!r}; known: {sorted(self.catalog)}")
            if object_id not in self.in_scene:
                raise SimInputError(f"{object_id} is not in the scene; spawn it first")
            obj = self.catalog[object_id]
            if grasp_type not in obj.grasps:
                raise SimInputError(f"{grasp_type!r} is not annotated for {object_id}; "
                                    f"applicable: {list(obj.grasp_types)}")
            if not (np.isfinite(speed) and 0.25 <= speed <= 4.0):
                raise SimInputError("speed must lie in [0.25, 4]")
            if not (np.isfinite(hand_scale) and 0.85 <= hand_scale <= 1.15):
                raise SimInputError("hand_scale must lie in [0.85, 1.15]")
            object_pose, eyes = self.object_pose(object_id), self.eye_midpoint()
        motion = generate_demonstration(
            grasp_type, obj, object_pose, scene.demonstrator_start_pose(), hand_scale=hand_scale, speed=speed,
            seed=seed, rate_hz=self.config.control_hz, viewpoint=eyes, open_hand_start=True,
        )
        with self.lock:
            self._refuse_while_demonstrating()
            if object_id not in self.in_scene or \
                    np.linalg.norm(self.object_pose(object_id)[:3, 3] - object_pose[:3, 3]) > MAX_PLANNING_MOTION_M:
                raise SimInputError(f"{object_id} was moved or removed while the demonstration was planned; ask again")
            self.playback = build_playback(motion, self.time_s, self.tick_ns * 1e-9)
            self.hand.set_scale(self.model, hand_scale)
            self._drive_demonstrator(self.time_s)
            mujoco.mj_forward(self.model, self.data)
            detail = {
                "grasp_type": grasp_type, "object_id": object_id, "start_ns": self.stamp_ns,
                "duration_s": (self.playback.ticks - 1) * self.playback.tick_s,
                "phase_times_s": {k: float(v) for k, v in motion.phases.as_dict().items()},
            }
            if self.config.c3d_dir is not None:
                path = Path(self.config.c3d_dir) / f"demo_{self.stamp_ns}_{grasp_type}_{object_id}.c3d"
                detail["c3d"] = str(export_c3d(motion, path))
            return detail

    # ------------------------------------------------------------------ errors and state
    def inject_errors(self, levels: ErrorLevels) -> dict:
        """Replace every error level (and draw new encoder offsets and camera errors from ``levels.seed``)."""
        with self.lock:
            self.errors = ErrorModel(levels, self.layout.joint_names, self.config.cameras)
            self._readings = None
            return levels.as_dict()

    def state(self) -> dict:
        """A summary: time, objects in the scene, demonstration, error levels, command counters and
        every commandable joint with its limits (``None`` = unbounded) and group."""
        with self.lock:
            playback = self.playback
            return {
                "stamp_ns": self.stamp_ns,
                "tick": self.tick,
                "in_scene": sorted(self.in_scene),
                "objects": sorted(self.catalog),
                "cameras": list(self.config.cameras),
                "demonstration": None if playback is None else {
                    "grasp_type": playback.grasp_type, "object_id": playback.object_id,
                    "phase": playback.phase[self._shown_tick],
                    "remaining_s": max(0.0, playback.end_s - self.time_s),
                },
                "errors": self.errors.levels.as_dict(),
                "commands": dict(self.commands.counts),
                "instabilities": self.instabilities,
                "joints": {
                    name: [float(lo) if np.isfinite(lo) else None, float(hi) if np.isfinite(hi) else None]
                    for name, lo, hi in zip(self.commands.names, self.commands.lower, self.commands.upper)
                },
                "joint_groups": {group: list(names) for group, names in robot.ACTUATOR_GROUPS.items()},
                "rates_hz": {"physics": self.config.physics_hz, "control": self.config.control_hz,
                             "camera": self.config.camera_hz},
            }

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def export_c3d(motion: HumanGraspMotion, path: str | Path) -> Path:
    """Write a HumanGraspMotion's markers (world frame) as a C3D file with the §5.4 marker names."""
    return c3d.write_markers_c3d(path, motion.markers, motion.rate_hz, motion.marker_names)
