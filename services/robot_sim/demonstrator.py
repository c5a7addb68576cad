"""The demonstrator: a kinematic human right hand with forearm (issue item 6, DESIGN §5 robot_sim).

Geometry comes from :mod:`grasp.humanhand` (the reference hand, uniformly scalable 0.85–1.15) and
motion from :func:`grasp.synth.generate_demonstration`, a human grasp motion generator that knows
nothing of the VSG model. Each rigid segment (forearm, palm, 15 phalanges) is a **mocap body**
posed every control tick by forward kinematics of the motion's hand pose and finger joints, so
the hand is exactly where the motion says, with no dynamics. Its geoms are visual only (no
collisions): a human grasp need not be simulated with contact physics. The object is carried
kinematically: while the motion lifts it and puts it back (``t_lift`` to ``t_place``) its free
joint follows the motion's object pose (velocity from the motion, gravity compensated), and
physics takes over again when it is back on the table.

The hand is built once at the reference size; another ``hand_scale`` rescales the geoms in the
compiled model (sizes, offsets and bounding radii), which is exact for a uniformly scaled hand.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from grasp.humanhand import DIGIT_NAMES, SEGMENT_NAMES, HumanHand
from grasp.synth import HumanGraspMotion, PhaseTimes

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


PHASES = ("rest", "reach", "enclose", "hold", "lift", "put_back", "release", "return")
"""Phase labels: before ``t_start`` rest; reach until ``t_pre`` (maximum aperture, the preshape);
enclose until ``t_end`` (hand closed on the contacts); hold until ``t_lift``; lift until
``t_lifted``; put back until ``t_place``; release until ``t_release``; return until ``t_return``,
then rest again."""


def phase_labels(t: np.ndarray, phases: PhaseTimes) -> list[str]:
    """The phase label of every sample time ``t`` (s from the motion's start)."""
    bounds = [phases.t_start, phases.t_pre, phases.t_end, phases.t_lift, phases.t_lifted, phases.t_place,
              phases.t_release, phases.t_return]
    index = np.searchsorted(np.asarray(bounds), t, side="right")
    return [PHASES[i] if i < len(PHASES) else "rest" for i in index]


@dataclass
class Playback:
    """A demonstration laid out on the control ticks: everything the simulator writes or reports.

    The motion is generated at the control rate, so sample k plays at ``start_s + k * tick_s``.
    Per tick: ``segment_pos`` (K, 17, 3) and ``segment_quat`` (K, 17, 4) of the hand's mocap
    bodies, ``hand_pose`` (K, 4, 4), ``fingertips`` (K, 5, 3) world, ``phase`` labels, and
    ``carried`` (K,) the ticks at which the object moves with the hand, and its free-joint state
    then: ``object_qpos`` (K, 7: position, quaternion w x y z) from the motion's ``object_pose`` and
    ``object_qvel`` (K, 6: linear velocity in the world, angular velocity in the body frame) by
    finite differences.
    """

    motion: HumanGraspMotion
    start_s: float
    tick_s: float
    segment_pos: np.ndarray
    segment_quat: np.ndarray
    phase: list[str]
    carried: np.ndarray
    object_qpos: np.ndarray
    object_qvel: np.ndarray

    @property
    def grasp_type(self) -> str:
        return self.motion.grasp_type

    @property
    def object_id(self) -> str:
        return self.motion.object_id

    @property
    def hand_pose(self) -> np.ndarray:
        return self.motion.hand_pose

    @property
    def fingertips(self) -> np.ndarray:
        return self.motion.fingertips_world

    @property
    def ticks(self) -> int:
        return len(self.phase)

    @property
    def end_s(self) -> float:
        return self.start_s + (self.ticks - 1) * self.tick_s

    def tick_at(self, now_s: float) -> int:
        """Index of the sample at simulation time ``now_s`` (clamped to the motion)."""
        return int(min(max(round((now_s - self.start_s) / self.tick_s), 0), self.ticks - 1))

    def finished(self, now_s: float) -> bool:
        return now_s >= self.end_s - 1e-9


def build_playback(motion: HumanGraspMotion, start_s: float, tick_s: float) -> Playback:
    """Precompute the per-tick mocap poses of a motion generated at the control rate (world frame)."""
    if abs(motion.rate_hz * tick_s - 1.0) > 1e-9:
        raise ValueError(f"the motion is sampled at {motion.rate_hz} Hz, the control ticks at {1 / tick_s} Hz")
    hand = HumanHand(motion.hand_scale)
    world = segment_world_poses(hand, motion.hand_pose, motion.finger_joints)
    phases = motion.phases
    t = np.asarray(motion.t, float)
    poses = motion.object_pose
    following = np.concatenate([poses[1:], poses[-1:]])
    rotation = Rotation.from_matrix(poses[:, :3, :3])
    angular_world = (Rotation.from_matrix(following[:, :3, :3]) * rotation.inv()).as_rotvec() / tick_s
    return Playback(
        motion=motion,
        start_s=start_s,
        tick_s=tick_s,
        segment_pos=world[..., :3, 3].copy(),
        segment_quat=_quat_wxyz(world[..., :3, :3]),
        phase=phase_labels(t, phases),
        carried=(t > phases.t_lift) & (t <= phases.t_place),
        object_qpos=np.concatenate([poses[:, :3, 3], np.roll(rotation.as_quat(), 1, axis=-1)], axis=-1),
        object_qvel=np.concatenate([(following[:, :3, 3] - poses[:, :3, 3]) / tick_s,
                                    np.einsum("nji,nj->ni", poses[:, :3, :3], angular_world)], axis=-1),
    )
