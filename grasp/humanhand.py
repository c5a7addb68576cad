"""Kinematic human right hand with forearm: the reference hand of graspcycle (thesis §5.4, §7.3.2).

The reference (MMM) hand is 0.19 m long, measured as in §7.3.2 from the hand's base (wrist joint
centre) to the tip of the straight middle finger. Segment lengths follow the anthropometric
proportions of Buchholz et al. (1992) as fractions of hand length; a hand of another size is the
reference hand scaled uniformly by ``scale`` (0.85–1.15 for the demonstrators we synthesise), so the
normalisation of §7.3.2 is the ratio r_H = scale.

Hand frame (right-handed; origin at the palm centre, halfway between wrist and knuckles on the
palm's mid-plane):

* x: volar palm normal, pointing out of the palm (towards a grasped object),
* y: radial, towards the thumb side of the hand,
* z: distal, along the middle metacarpal towards the fingers.

For a flat hand this is the frame of thesis Eq 5.24 with x the normal of the thumb–middle–pinkie
plane and y = (middle − palm) × x; the thesis completes it with z = y × x, which is left-handed, we
use z = x × y. The mocap markers of §5.4 are placed so that Eq 5.23 (z from RMI to RPM, y from the
RPTS–RPPS line) yields the axes (y, −x, −z) of this frame for a flat hand.

Each digit is a chain of three segments (proximal, middle, distal phalanx; for the thumb:
metacarpal, proximal, distal phalanx, the thumb's first joint being the carpometacarpal joint) with
four joints in this order: abduction about the digit's local x, then three flexion joints about the
abducted local y. The last flexion joint is coupled to the one before it (DIP = 2/3 PIP, thumb
IP = MCP), which makes the fingertip position a one-to-one function of three free joint angles and
gives a closed-form inverse kinematics (§7.3.2: a plane spanned by the flexion joints and the tip).
Fingertips are rounded: the "fingertip position" is the centre of the fingertip sphere, which
touches a surface when it is ``tip_radius`` away from it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

REFERENCE_HAND_LENGTH = 0.19
"""Wrist joint centre to the tip of the straight middle finger of the reference hand, metres."""
HAND_SCALE_RANGE = (0.5, 2.0)
"""Scales of the reference hand a :class:`HumanHand` may take."""

DIGIT_NAMES: tuple[str, ...] = ("thumb", "index", "middle", "ring", "pinkie")

JOINT_NAMES: tuple[str, ...] = (
    "thumb_cmc_abd", "thumb_cmc_flex", "thumb_mcp", "thumb_ip",
    "index_mcp_abd", "index_mcp", "index_pip", "index_dip",
    "middle_mcp_abd", "middle_mcp", "middle_pip", "middle_dip",
    "ring_mcp_abd", "ring_mcp", "ring_pip", "ring_dip",
    "pinkie_mcp_abd", "pinkie_mcp", "pinkie_pip", "pinkie_dip",
)
N_JOINTS = len(JOINT_NAMES)
JOINTS_PER_DIGIT = 4

SEGMENT_NAMES: tuple[str, ...] = ("proximal", "middle", "distal")

MARKER_NAMES: tuple[str, ...] = ("RPM", "RPTS", "RPPS", "RTH", "RIN", "RMI", "RRI", "RPI")
"""Mocap markers of §5.4 on the right hand. RPM: back of the hand (hand position); RPTS, RPPS: thumb
and pinkie side of the hand (orientation, Eq 5.23); then one marker on each fingertip's nail in
fingertip order. The thesis names RPM, RPTS, RPPS and RMI (the middle-finger marker of Eq 5.23); the
names of the other four fingertip markers (RTH thumb, RIN index, RRI ring, RPI pinkie) are ours."""

FINGERTIP_MARKER_INDEX = 3
"""MARKER_NAMES[FINGERTIP_MARKER_INDEX + i] is the marker on digit i."""

PALM_HALF_THICKNESS = 0.014
"""Reference hand: palm centre to the volar (and dorsal) skin along x, metres."""
PALM_HALF_WIDTH = 0.043
PALM_HALF_LENGTH = 0.044
WRIST_Z = -0.042
"""Wrist joint centre on the hand's z axis (reference hand), metres."""
FOREARM_LENGTH = 0.26
FOREARM_RADIUS = 0.028
MARKER_RADIUS = 0.004

_L = REFERENCE_HAND_LENGTH


def _rot_x(angle: float) -> np.ndarray:
    return Rotation.from_rotvec([angle, 0.0, 0.0]).as_matrix()


def _frame_from_axes(z_dir: np.ndarray, x_hint: np.ndarray) -> np.ndarray:
    """Rotation whose z column is ``z_dir`` and whose x column is ``x_hint`` made orthogonal to it."""
    z = np.asarray(z_dir, float) / np.linalg.norm(z_dir)
    x = np.asarray(x_hint, float) - np.dot(x_hint, z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


@dataclass(frozen=True)
class DigitGeometry:
    """One digit of the reference hand, all in the hand frame (metres, radians).

    The digit's local frame at its first joint is ``base_rot`` (columns = local axes in the hand
    frame): local z points along the straight digit, local x is the flexion direction (the pad
    side), abduction turns about local x and flexion about the abducted local y.
    """

    name: str
    base_pos: np.ndarray
    base_rot: np.ndarray
    lengths: tuple[float, float, float]
    coupling: float
    limits: np.ndarray = field(repr=False)
    tip_radius: float = 0.009
    segment_radii: tuple[float, float, float] = (0.010, 0.009, 0.008)

    def scaled(self, scale: float) -> "DigitGeometry":
        return DigitGeometry(
            name=self.name,
            base_pos=self.base_pos * scale,
            base_rot=self.base_rot,
            lengths=tuple(l * scale for l in self.lengths),
            coupling=self.coupling,
            limits=self.limits,
            tip_radius=self.tip_radius * scale,
            segment_radii=tuple(r * scale for r in self.segment_radii),
        )


def _finger(name: str, base: tuple, splay: float, fractions: tuple, tip_radius: float,
            radii: tuple, abd_limit: tuple) -> DigitGeometry:
    proximal, middle, distal = (f * _L for f in fractions)
    return DigitGeometry(
        name=name,
        base_pos=np.array(base, float),
        base_rot=_rot_x(splay),
        lengths=(proximal, middle, distal - tip_radius),
        coupling=2.0 / 3.0,
        limits=np.array([abd_limit, (-0.35, 1.60), (0.0, 1.85), (0.0, 1.85 * 2.0 / 3.0)]),
        tip_radius=tip_radius,
        segment_radii=radii,
    )


REFERENCE_DIGITS: tuple[DigitGeometry, ...] = (
    DigitGeometry(
        name="thumb",
        base_pos=np.array([0.010, 0.026, -0.026]),
        base_rot=_frame_from_axes(np.array([0.45, 0.55, 0.70]), np.array([0.75, -0.62, 0.10])),
        lengths=(0.251 * _L, 0.196 * _L, 0.158 * _L - 0.0100),
        coupling=1.0,
        limits=np.array([(-0.70, 0.90), (-0.35, 1.20), (0.0, 1.20), (0.0, 1.20)]),
        tip_radius=0.0100,
        segment_radii=(0.013, 0.0105, 0.0100),
    ),
    _finger("index", (0.0, 0.032, 0.044), -0.08, (0.245, 0.143, 0.097), 0.0085,
            (0.0095, 0.0088, 0.0085), (-0.35, 0.35)),
    _finger("middle", (0.0, 0.010, 0.046), 0.0,
            tuple(f * (0.102 / _L) / 0.544 for f in (0.266, 0.170, 0.108)), 0.0090,
            (0.0098, 0.0092, 0.0090), (-0.30, 0.30)),
    _finger("ring", (0.0, -0.011, 0.043), 0.05, (0.244, 0.165, 0.107), 0.0085,
            (0.0092, 0.0087, 0.0085), (-0.30, 0.30)),
    _finger("pinkie", (0.0, -0.030, 0.036), 0.12, (0.204, 0.117, 0.093), 0.0075,
            (0.0082, 0.0078, 0.0075), (-0.30, 0.45)),
)

_MARKER_BASE = np.array([
    [-(PALM_HALF_THICKNESS + MARKER_RADIUS), 0.0, 0.0],          # RPM, back of the hand
    [-0.006, PALM_HALF_WIDTH + MARKER_RADIUS, 0.028],             # RPTS, thumb side
    [-0.006, -(PALM_HALF_WIDTH + MARKER_RADIUS), 0.022],          # RPPS, pinkie side
])


@dataclass(frozen=True)
class HandKinematics:
    """Forward kinematics result; leading axes ``...`` are those of the joint-angle input.

    ``segment_frames[..., d, s]`` is the 4×4 pose (hand frame) of segment s of digit d: origin at the
    segment's proximal joint, z along the segment, x to the pad side, y the flexion axis.
    ``joint_positions[..., d, s]`` is that origin; ``fingertips[..., d]`` the fingertip sphere centre.
    """

    segment_frames: np.ndarray
    joint_positions: np.ndarray
    fingertips: np.ndarray


@dataclass(frozen=True)
class SegmentSpec:
    """One body of the demonstrator hand's tree, for building an MJCF (metres, radians).

    ``pos``/``quat`` (w, x, y, z) place the body in its parent's frame at zero joint angles. A body
    has at most one hinge joint at its origin (``joint_axis`` in the body frame, ``joint_range``).
    ``geom`` is ``"capsule"`` (from the origin to ``(0, 0, length)``, radius ``radius``), ``"sphere"``
    (at ``(0, 0, length)``), ``"box"`` (half extents ``size``, centred at ``geom_pos``) or ``None``.
    """

    name: str
    parent: str | None
    pos: np.ndarray
    quat: np.ndarray
    joint_name: str | None = None
    joint_axis: np.ndarray | None = None
    joint_range: tuple[float, float] | None = None
    geom: str | None = None
    length: float = 0.0
    radius: float = 0.0
    size: np.ndarray | None = None
    geom_pos: np.ndarray | None = None


def _rot_y_stack(angle: np.ndarray) -> np.ndarray:
    """Rotations about local y, shape angle.shape + (3, 3)."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(angle.shape + (3, 3))
    out[..., 0, 0] = c
    out[..., 0, 2] = s
    out[..., 1, 1] = 1.0
    out[..., 2, 0] = -s
    out[..., 2, 2] = c
    return out


def _rot_x_stack(angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(angle.shape + (3, 3))
    out[..., 0, 0] = 1.0
    out[..., 1, 1] = c
    out[..., 1, 2] = -s
    out[..., 2, 1] = s
    out[..., 2, 2] = c
    return out


class HumanHand:
    """The reference human right hand scaled by ``scale`` (hand length = 0.19 m · scale)."""

    def __init__(self, scale: float = 1.0):
        lo, hi = HAND_SCALE_RANGE
        if not np.isfinite(scale) or not lo <= scale <= hi:
            raise ValueError(f"hand scale must be a finite number in [{lo}, {hi}], got {scale!r}")
        self.scale = float(scale)
        self.digits: tuple[DigitGeometry, ...] = tuple(d.scaled(self.scale) for d in REFERENCE_DIGITS)
        self.tip_radii = np.array([d.tip_radius for d in self.digits])
        self.palm_half_thickness = PALM_HALF_THICKNESS * self.scale
        lo = np.concatenate([d.limits[:, 0] for d in self.digits])
        hi = np.concatenate([d.limits[:, 1] for d in self.digits])
        self.joint_limits = np.column_stack([lo, hi])
        self._ik_tables = [self._ik_table(d) for d in self.digits]

    @property
    def length(self) -> float:
        """Hand length (wrist to straight middle fingertip), metres: the l_H of §7.3.2."""
        return REFERENCE_HAND_LENGTH * self.scale

    @property
    def wrist_position(self) -> np.ndarray:
        return np.array([0.0, 0.0, WRIST_Z * self.scale])

    # ------------------------------------------------------------------ joint space helpers
    def couple(self, q: np.ndarray) -> np.ndarray:
        """Return ``q`` (..., 20) with each digit's last flexion joint set by its coupling rule."""
        q = np.array(q, float, copy=True)
        for i, d in enumerate(self.digits):
            q[..., 4 * i + 3] = d.coupling * q[..., 4 * i + 2]
        return q

    def clip(self, q: np.ndarray) -> np.ndarray:
        """Clip joint angles into their limits (then re-apply the coupling)."""
        return self.couple(np.clip(q, self.joint_limits[:, 0], self.joint_limits[:, 1]))

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        q = np.asarray(q)
        return bool(np.all(q >= self.joint_limits[:, 0] - tol) and np.all(q <= self.joint_limits[:, 1] + tol))

    # ------------------------------------------------------------------ forward kinematics
    def forward(self, q: np.ndarray) -> HandKinematics:
        """Forward kinematics of all digits; ``q`` has shape (..., 20), radians."""
        q = np.asarray(q, float)
        if q.shape[-1] != N_JOINTS:
            raise ValueError(f"expected {N_JOINTS} joint angles in the last axis, got shape {q.shape}")
        lead = q.shape[:-1]
        frames = np.zeros(lead + (5, 3, 4, 4))
        frames[..., 3, 3] = 1.0
        joints = np.zeros(lead + (5, 3, 3))
        tips = np.zeros(lead + (5, 3))
        for i, d in enumerate(self.digits):
            abd, q1, q2, q3 = (q[..., 4 * i + k] for k in range(4))
            r_abd = d.base_rot @ _rot_x_stack(abd)
            p = np.broadcast_to(d.base_pos, lead + (3,)).copy()
            cumulative = np.zeros(lead)
            for s, (angle, length) in enumerate(zip((q1, q2, q3), d.lengths)):
                cumulative = cumulative + angle
                rot = r_abd @ _rot_y_stack(cumulative)
                frames[..., i, s, :3, :3] = rot
                frames[..., i, s, :3, 3] = p
                joints[..., i, s, :] = p
                p = p + rot[..., :, 2] * length
            tips[..., i, :] = p
        return HandKinematics(segment_frames=frames, joint_positions=joints, fingertips=tips)

    def fingertips(self, q: np.ndarray) -> np.ndarray:
        """Fingertip sphere centres (..., 5, 3) in the hand frame, metres."""
        return self.forward(q).fingertips

    # ------------------------------------------------------------------ inverse kinematics
    @staticmethod
    def _ik_table(d: DigitGeometry, n: int = 4001) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reach ρ(q2) and tip angle β(q2) of the coupled planar chain for q2 ≥ 0 (ρ decreasing)."""
        l1, l2, l3 = d.lengths
        q2 = np.linspace(max(0.0, d.limits[2, 0]), d.limits[2, 1], n)
        tip = l1 + l2 * np.exp(1j * q2) + l3 * np.exp(1j * (1.0 + d.coupling) * q2)
        return q2, np.abs(tip), np.angle(tip)

    def inverse(self, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closed-form per-digit IK (§7.3.2): fingertip centres (..., 5, 3) → joints (..., 20).

        For each digit the abduction angle turns the flexion plane through the target; inside that
        plane the coupled three-link chain's reach fixes the middle flexion angle and the direction to
        the target fixes the first one. Angles are clipped to the joint limits, so unreachable targets
        get the nearest posture on the limits. Returns the joint angles and the remaining fingertip
        error (..., 5) in metres.
        """
        targets = np.asarray(targets, float)
        if targets.shape[-2:] != (5, 3):
            raise ValueError(f"expected fingertip targets of shape (..., 5, 3), got {targets.shape}")
        lead = targets.shape[:-2]
        q = np.zeros(lead + (N_JOINTS,))
        for i, (d, (q2_grid, reach, beta)) in enumerate(zip(self.digits, self._ik_tables)):
            local = (targets[..., i, :] - d.base_pos) @ d.base_rot
            dx, dy, dz = local[..., 0], local[..., 1], local[..., 2]
            abd = np.arctan2(-dy * np.sign(dz + (dz == 0)), np.abs(dz))
            abd = np.clip(abd, d.limits[0, 0], d.limits[0, 1])
            v = -dy * np.sin(abd) + dz * np.cos(abd)
            distance = np.hypot(dx, v)
            q2 = np.interp(distance, reach[::-1], q2_grid[::-1])
            q2 = np.clip(q2, d.limits[2, 0], d.limits[2, 1])
            tip_angle = np.interp(q2, q2_grid, beta)
            q1 = np.clip(np.arctan2(dx, v) - tip_angle, d.limits[1, 0], d.limits[1, 1])
            q[..., 4 * i] = abd
            q[..., 4 * i + 1] = q1
            q[..., 4 * i + 2] = q2
            q[..., 4 * i + 3] = d.coupling * q2
        error = np.linalg.norm(self.fingertips(q) - targets, axis=-1)
        return q, error

    # ------------------------------------------------------------------ markers and geometry
    def markers(self, q: np.ndarray) -> np.ndarray:
        """Mocap marker centres (..., 8, 3) in the hand frame, in MARKER_NAMES order.

        Hand markers sit on the skin of the back and the two sides of the hand; fingertip markers on
        each nail, ``tip_radius + MARKER_RADIUS`` from the fingertip centre on the dorsal side.
        """
        kin = self.forward(q)
        lead = kin.fingertips.shape[:-2]
        out = np.zeros(lead + (len(MARKER_NAMES), 3))
        out[..., :3, :] = _MARKER_BASE * self.scale
        dorsal = -kin.segment_frames[..., :, 2, :3, 0]
        offset = (self.tip_radii + MARKER_RADIUS * self.scale)[:, None]
        out[..., FINGERTIP_MARKER_INDEX:, :] = kin.fingertips + dorsal * offset
        return out

    def rest_posture(self) -> np.ndarray:
        """A relaxed, slightly flexed hand (20,), radians."""
        q = np.zeros(N_JOINTS)
        q[0:3] = (0.50, 0.20, 0.10)
        for i in range(1, 5):
            q[4 * i + 1: 4 * i + 3] = (0.35, 0.55)
        return self.couple(q)

    def open_posture(self) -> np.ndarray:
        """The open hand of a markerless demonstration's start (thesis §8.2, the tracker's
        initialisation): fingers extended and spread, the thumb abducted to the side, radians (20,)."""
        q = np.zeros(N_JOINTS)
        q[0:3] = (-0.20, -0.10, 0.10)
        for i, spread in zip(range(1, 5), (-0.15, 0.0, 0.12, 0.25)):
            q[4 * i: 4 * i + 3] = (spread, 0.05, 0.08)
        return self.couple(q)

    def forearm_pose(self, hand_pose: np.ndarray) -> np.ndarray:
        """World pose(s) (..., 4, 4) of the forearm frame (at the wrist, axes of the hand frame)."""
        offset = np.eye(4)
        offset[:3, 3] = self.wrist_position
        return np.asarray(hand_pose) @ offset

    def segment_tree(self) -> list[SegmentSpec]:
        """Body tree forearm → hand → 5 digits × 3 phalanges (+ fingertip spheres) for an MJCF.

        The forearm body's frame is at the wrist with the hand frame's axes (see ``forearm_pose``);
        its capsule runs proximally along −z. Each digit has an abduction body at its first joint
        (no geometry) and then one body per segment with its flexion hinge and a capsule, and the
        fingertip sphere on the distal body. Coupled joints are listed as ordinary hinges; the
        coupling is the caller's (they receive coupled angles from the motion generator).
        """
        s = self.scale
        identity = np.array([1.0, 0.0, 0.0, 0.0])
        tree = [
            SegmentSpec("forearm", None, np.zeros(3), identity, geom="capsule",
                        length=-FOREARM_LENGTH * s, radius=FOREARM_RADIUS * s),
            SegmentSpec("hand", "forearm", -self.wrist_position, identity, geom="box",
                        size=np.array([PALM_HALF_THICKNESS, PALM_HALF_WIDTH, PALM_HALF_LENGTH]) * s,
                        geom_pos=np.array([0.0, 0.0, 0.0])),
        ]
        y_axis = np.array([0.0, 1.0, 0.0])
        for i, d in enumerate(self.digits):
            quat_xyzw = Rotation.from_matrix(d.base_rot).as_quat()
            base_quat = np.roll(quat_xyzw, 1)
            tree.append(SegmentSpec(
                f"{d.name}_base", "hand", d.base_pos.copy(), base_quat,
                joint_name=JOINT_NAMES[4 * i], joint_axis=np.array([1.0, 0.0, 0.0]),
                joint_range=tuple(d.limits[0])))
            parent = f"{d.name}_base"
            offset = np.zeros(3)
            for k, seg in enumerate(SEGMENT_NAMES):
                name = f"{d.name}_{seg}"
                tree.append(SegmentSpec(
                    name, parent, offset, identity, joint_name=JOINT_NAMES[4 * i + 1 + k],
                    joint_axis=y_axis.copy(), joint_range=tuple(d.limits[1 + k]), geom="capsule",
                    length=d.lengths[k], radius=d.segment_radii[k]))
                parent, offset = name, np.array([0.0, 0.0, d.lengths[k]])
            tree.append(SegmentSpec(f"{d.name}_tip", parent, offset, identity, geom="sphere",
                                    radius=d.tip_radius))
        return tree
