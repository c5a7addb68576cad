"""The demonstrator: a kinematic human right hand with forearm (issue item 6, DESIGN §5 robot_sim).

Geometry comes from :mod:`grasp.humanhand` (the reference hand, uniformly scalable 0.85–1.15) and
motion from :func:`grasp.synth.generate_demonstration`, a human grasp motion generator that knows
nothing of the VSG model. Each rigid segment (forearm, palm, 15 phalanges) is a **mocap body**
posed every control tick by forward kinematics of the motion's hand pose and finger joints, so
the hand is exactly where the motion says, with no dynamics. Its geoms are visual only (no
collisions): a human grasp need not be simulated with contact physics. Between closing the hand
(the grasp's Tend) and releasing it after putting the object back, the object is carried
kinematically: its free joint follows the hand (pose relative to the hand frozen at Tend, velocity
from the hand's motion, gravity compensated), and falls back under physics at release.

The hand is built once at the reference size; another ``hand_scale`` rescales the geoms in the
compiled model (sizes, offsets and bounding radii), which is exact for a uniformly scaled hand.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from grasp.humanhand import DIGIT_NAMES, SEGMENT_NAMES, HumanHand

SKIN_RGBA = (0.87, 0.67, 0.55, 1.0)
PREFIX = "demo_"
PARK_POSITION = np.array([0.0, -4.0, 0.5])
"""Where the hand waits between demonstrations: behind the robot, out of every camera's view."""


def segment_body_names() -> list[str]:
    """Mocap body names in the order of :func:`segment_world_poses`: forearm, hand, digits × segments."""
    names = [f"{PREFIX}forearm", f"{PREFIX}hand"]
    names += [f"{PREFIX}{d}_{s}" for d in DIGIT_NAMES for s in SEGMENT_NAMES]
    return names


def tip_geom_names() -> list[str]:
    """The fingertip sphere geoms, thumb … pinkie."""
    return [f"{PREFIX}{d}_tip" for d in DIGIT_NAMES]


def add_demonstrator(spec: mujoco.MjSpec) -> None:
    """Add the reference-size hand to ``spec`` as visual-only mocap bodies, parked out of view."""
    hand = HumanHand(1.0)
    bodies: dict[str, mujoco.MjsBody] = {}
    for segment in hand.segment_tree():
        if segment.geom is None:
            continue
        if segment.name.endswith("_tip"):
            body, pos = bodies[segment.parent], np.asarray(segment.pos, float)
        else:
            body = spec.worldbody.add_body(name=PREFIX + segment.name, mocap=True, pos=PARK_POSITION)
            bodies[segment.name] = body
            pos = np.zeros(3)
        geom = body.add_geom(name=PREFIX + segment.name, rgba=SKIN_RGBA, contype=0, conaffinity=0, group=1)
        if segment.geom == "capsule":
            geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
            geom.size = [segment.radius, abs(segment.length) / 2, 0]
            geom.pos = pos + [0, 0, segment.length / 2]
        elif segment.geom == "sphere":
            geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
            geom.size = [segment.radius, 0, 0]
            geom.pos = pos + [0, 0, segment.length]
        elif segment.geom == "box":
            geom.type = mujoco.mjtGeom.mjGEOM_BOX
            geom.size = np.asarray(segment.size, float)
            geom.pos = pos + np.asarray(segment.geom_pos if segment.geom_pos is not None else np.zeros(3))
        else:
            raise ValueError(f"unknown demonstrator geom type {segment.geom!r}")


def segment_world_poses(hand: HumanHand, hand_pose: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """World poses (..., 17, 4, 4) of forearm, palm and phalanges for hand poses (..., 4, 4) and joints (..., 20)."""
    hand_pose = np.asarray(hand_pose, float)
    frames = hand.forward(joints).segment_frames
    lead = frames.shape[:-4]
    local = np.concatenate(
        [
            np.broadcast_to(hand.forearm_pose(np.eye(4)), lead + (1, 4, 4)),
            np.broadcast_to(np.eye(4), lead + (1, 4, 4)),
            frames.reshape(lead + (15, 4, 4)),
        ],
        axis=-3,
    )
    return hand_pose[..., None, :, :] @ local


def _quat_wxyz(rotations: np.ndarray) -> np.ndarray:
    xyzw = Rotation.from_matrix(rotations.reshape(-1, 3, 3)).as_quat()
    return np.roll(xyzw, 1, axis=-1).reshape(rotations.shape[:-2] + (4,))


class DemonstratorHand:
    """The demonstrator's bodies in a compiled model: scaling and posing."""

    def __init__(self, model: mujoco.MjModel):
        names = segment_body_names()
        self.body_ids = np.array([model.body(n).id for n in names])
        self.mocap_ids = model.body_mocapid[self.body_ids]
        self.geom_ids = np.array([i for i in range(model.ngeom) if model.geom(i).name.startswith(PREFIX)])
        self.tip_geom_ids = np.array([model.geom(n).id for n in tip_geom_names()])
        self.distal_geom_ids = np.array([model.geom(f"{PREFIX}{d}_distal").id for d in DIGIT_NAMES])
        self._tip_radii = model.geom_size[self.tip_geom_ids, 0].copy()
        self.hand_body_id = int(self.body_ids[1])
        self._size = model.geom_size[self.geom_ids].copy()
        self._pos = model.geom_pos[self.geom_ids].copy()
        self._rbound = model.geom_rbound[self.geom_ids].copy()
        self._aabb = model.geom_aabb[self.geom_ids].copy()
        self.scale = 1.0

    def set_scale(self, model: mujoco.MjModel, scale: float) -> None:
        """Rescale every demonstrator geom (the hand is the reference hand scaled uniformly)."""
        model.geom_size[self.geom_ids] = self._size * scale
        model.geom_pos[self.geom_ids] = self._pos * scale
        model.geom_rbound[self.geom_ids] = self._rbound * scale
        model.geom_aabb[self.geom_ids] = self._aabb * scale
        self.scale = float(scale)

    @property
    def tip_radii(self) -> np.ndarray:
        """Fingertip sphere radii (5,) at the current scale, metres."""
        return self._tip_radii * self.scale

    def pose(self, data: mujoco.MjData, positions: np.ndarray, quats: np.ndarray) -> None:
        """Place the segments at world ``positions`` (17, 3) and orientations ``quats`` (17, 4, wxyz)."""
        data.mocap_pos[self.mocap_ids] = positions
        data.mocap_quat[self.mocap_ids] = quats

    def park(self, data: mujoco.MjData) -> None:
        data.mocap_pos[self.mocap_ids] = PARK_POSITION
        data.mocap_quat[self.mocap_ids] = (1.0, 0.0, 0.0, 0.0)


@dataclass
class Playback:
    """A demonstration resampled to the control ticks: everything the simulator writes or reports.

    Arrays are per tick k (time ``start_s + k * tick_s``): ``segment_pos`` (K, 17, 3),
    ``segment_quat`` (K, 17, 4), ``hand_pose`` (K, 4, 4), ``fingertips`` (K, 5, 3) world, and
    ``phase`` (K,) names. The object is carried from tick ``attach_tick`` to ``release_tick``.
    """

    grasp_type: str
    object_id: str
    start_s: float
    tick_s: float
    segment_pos: np.ndarray
    segment_quat: np.ndarray
    hand_pose: np.ndarray
    fingertips: np.ndarray
    phase: list[str]
    attach_tick: int
    release_tick: int
    motion: object

    @property
    def ticks(self) -> int:
        return len(self.phase)

    def tick_at(self, now_s: float) -> int:
        """Index of the sample at simulation time ``now_s`` (clamped to the last one)."""
        return int(min(max(round((now_s - self.start_s) / self.tick_s), 0), self.ticks - 1))

    def finished(self, now_s: float) -> bool:
        return now_s >= self.start_s + (self.ticks - 1) * self.tick_s - 1e-9


def resample(times: np.ndarray, hand_pose: np.ndarray, joints: np.ndarray, tick_s: float):
    """Resample hand poses (N, 4, 4) and joints (N, 20) from ``times`` to a uniform ``tick_s`` grid."""
    grid = np.arange(times[0], times[-1] + 0.5 * tick_s, tick_s)
    grid = np.clip(grid, times[0], times[-1])
    position = np.stack([np.interp(grid, times, hand_pose[:, k, 3]) for k in range(3)], axis=-1)
    rotation = Slerp(times, Rotation.from_matrix(hand_pose[:, :3, :3]))(grid).as_matrix()
    pose = np.tile(np.eye(4), (len(grid), 1, 1))
    pose[:, :3, :3] = rotation
    pose[:, :3, 3] = position
    q = np.stack([np.interp(grid, times, joints[:, k]) for k in range(joints.shape[1])], axis=-1)
    return grid, pose, q


def build_playback(motion, hand: HumanHand, start_s: float, tick_s: float) -> Playback:
    """Precompute the per-tick segment poses of a HumanGraspMotion (world frame)."""
    times = np.asarray(motion.t, float)
    grid, pose, q = resample(times - times[0], np.asarray(motion.hand_pose, float), np.asarray(motion.joints), tick_s)
    world = segment_world_poses(hand, pose, q)
    fingertips = hand.fingertips(q) @ np.transpose(pose[:, :3, :3], (0, 2, 1)) + pose[:, None, :3, 3]
    phase_names, phase_starts = zip(*sorted(motion.phase_times.items(), key=lambda kv: kv[1]))
    phase_index = np.searchsorted(np.asarray(phase_starts) - times[0], grid + 1e-9, side="right") - 1
    phase = [phase_names[max(i, 0)] for i in phase_index]
    attach_tick = int(np.searchsorted(grid, motion.t_grasp - times[0] - 1e-9))
    release_tick = int(np.searchsorted(grid, motion.t_release - times[0] - 1e-9))
    return Playback(
        grasp_type=motion.grasp_type,
        object_id=motion.object_id,
        start_s=start_s,
        tick_s=tick_s,
        segment_pos=world[..., :3, 3].copy(),
        segment_quat=_quat_wxyz(world[..., :3, :3]),
        hand_pose=pose,
        fingertips=fingertips,
        phase=phase,
        attach_tick=attach_tick,
        release_tick=release_tick,
        motion=motion,
    )
