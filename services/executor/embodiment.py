"""The one fixed map between the primitive's hand frame and the ARMAR-IIIb hand frame (§7.3, §8.5.2).

Primitives, annotations and the VSG live in the reference human hand frame of
:mod:`grasp.humanhand` (H): origin at the palm centre on the palm's mid-plane, x the volar palm
normal, y radial (towards the thumb), z along the middle finger. The robot hand frame site
``{side}_hand_frame`` (R) sits on the flange with z along the fingers, −x the palm normal and y
across the hand (index at −y for the right hand, so −y is radial).

``T_HUMAN_ROBOT`` (R expressed in H) is a half turn about z plus a translation: the axes map as
x_R = −x_H, y_R = −y_H, z_R = z_H, and the origin is placed so that the centre of the robot's
grasping surface coincides with the centre of the human palm surface ((palm half thickness, 0, 0)
in H). The two hands differ here: the human thumb sits beside the palm and the object rests on
the palm's centre, while ARMAR-IIIb's thumb sits on the proximal palm part (palm 1) and sweeps
from pointing out of the palm towards the fingertips, so the robot holds an object against the
distal palm plate and the proximal finger links, opposite its thumb. The robot's grasping
centre is therefore taken on the palm pad's surface, between the outer fingers, ``GRASP_CENTRE_DISTAL_M``
distal of the knuckle line: far enough from the open thumb (which points out of the proximal palm,
about 4 cm proximal of the knuckles) that an object of the large size (scale 1.25) arriving along
the palm normal passes it, and near enough that the fingers wrap it with their proximal links.

The hand-size ratio of §8.5.2 is r = l_robot / l_reference with both lengths measured from the
hand's base to the tip of the straight middle finger: the flange to the middle fingertip site
for ARMAR-IIIb, ``REFERENCE_HAND_LENGTH`` for the reference hand.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from grasp.humanhand import PALM_HALF_THICKNESS, REFERENCE_HAND_LENGTH
from services.robot_sim import model as robot_model

HALF_TURN_Z = np.diag([-1.0, -1.0, 1.0])
GRASP_CENTRE_DISTAL_M = 0.035
"""The robot's grasping centre lies this far distal of its knuckle line (m), see the module docstring."""
GRASP_STANDOFF_M = 0.008
"""... and this far in front of the palm pad (m): the proximal finger links stand slightly proud of
the pad, so an object placed against the pad would already be pushed by them; the hand stops
just short of touching and the closing fingers draw the object in."""


@dataclass(frozen=True)
class HandEmbodiment:
    """Geometry of one robot hand at its zero pose, in its hand frame (m)."""

    side: str
    T_human_robot: np.ndarray
    """Pose of the robot hand frame in the human hand frame (4×4)."""
    hand_length_m: float
    palm_centre: np.ndarray
    """The grasping centre (see the module docstring), which the human palm centre maps to."""
    marker_in_hand: np.ndarray
    fingertips_open: np.ndarray
    """(5, 3) fingertip sites with every hand joint at zero (the open hand)."""
    body_points: np.ndarray
    """(n, 3) the open hand's collision geometry: the corners of its boxes (palm, thumb mount) and
    the end points of its capsules (finger and thumb links)."""
    body_radii: np.ndarray
    """(n,) the radius around each of ``body_points`` (m; 0 for box corners): the hand's surface
    lies within that of the points, its lowest point is the lowest point minus its radius."""

    @property
    def T_robot_human(self) -> np.ndarray:
        return np.linalg.inv(self.T_human_robot)

    @property
    def hand_length_ratio(self) -> float:
        """r of §8.5.2: robot hand length over the reference hand length."""
        return self.hand_length_m / REFERENCE_HAND_LENGTH

    def to_robot(self, points_human: np.ndarray) -> np.ndarray:
        """Points (..., 3) from the human hand frame to the robot hand frame."""
        T = self.T_robot_human
        return np.asarray(points_human, float) @ T[:3, :3].T + T[:3, 3]

    def to_human(self, points_robot: np.ndarray) -> np.ndarray:
        T = self.T_human_robot
        return np.asarray(points_robot, float) @ T[:3, :3].T + T[:3, 3]

    def robot_hand_pose(self, T_base_human: np.ndarray) -> np.ndarray:
        """The robot hand frame pose (base frame) for a human hand frame pose (base frame)."""
        return np.asarray(T_base_human, float) @ self.T_human_robot


@lru_cache(maxsize=2)
def hand_embodiment(side: str = "right") -> HandEmbodiment:
    """Measure the robot hand from the simulator's MJCF (zero pose) and build the fixed map."""
    if side not in robot_model.SIDES:
        raise ValueError(f"side must be one of {robot_model.SIDES}, got {side!r}")
    model = robot_model.load_model()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    frame = model.site(robot_model.HAND_FRAME_SITES[side]).id
    R, p = data.site_xmat[frame].reshape(3, 3), data.site_xpos[frame]

    def in_hand(point: np.ndarray) -> np.ndarray:
        return R.T @ (point - p)

    code = "R" if side == "right" else "L"
    tips = np.array([in_hand(data.site_xpos[model.site(s).id]) for s in robot_model.FINGERTIP_SITES[side]])
    knuckles = np.array([in_hand(data.xanchor[model.joint(f"{d.capitalize()}_{code}_J0").id])
                         for d in robot_model.DIGITS[1:]])
    pad = model.site(f"{side}_palm_pad").id
    pad_centre = in_hand(data.site_xpos[pad])
    pad_axes = R.T @ data.site_xmat[pad].reshape(3, 3)
    pad_surface_x = pad_centre[0] - float(np.abs(pad_axes[0]) @ model.site_size[pad])
    palm_centre = np.array([pad_surface_x - GRASP_STANDOFF_M, 0.5 * (knuckles[0, 1] + knuckles[-1, 1]),
                            knuckles[:, 2].mean() + GRASP_CENTRE_DISTAL_M])
    human_palm = np.array([PALM_HALF_THICKNESS, 0.0, 0.0])
    T = np.eye(4)
    T[:3, :3] = HALF_TURN_Z
    T[:3, 3] = human_palm - HALF_TURN_Z @ palm_centre
    marker = in_hand(data.site_xpos[model.site(robot_model.MARKER_SITES[side]).id])
    points, radii = _body_geometry(model, data, model.body(robot_model.HAND_BODIES[side]).id, in_hand)
    return HandEmbodiment(
        side=side, T_human_robot=T, hand_length_m=float(np.linalg.norm(tips[2])),
        palm_centre=palm_centre, marker_in_hand=marker, fingertips_open=tips, body_points=points, body_radii=radii,
    )


def _body_geometry(model: mujoco.MjModel, data: mujoco.MjData, hand_body: int, in_hand) -> tuple[np.ndarray, np.ndarray]:
    """Box corners and capsule end points (hand frame) with their radii of the colliding geoms of
    the hand body and its descendants (see ``HandEmbodiment.body_points``)."""
    points, radii = [], []
    for g in range(model.ngeom):
        body = int(model.geom_bodyid[g])
        while body not in (0, hand_body):
            body = int(model.body_parentid[body])
        if body != hand_body or (model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0):
            continue
        R, p, size = data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g], model.geom_size[g]
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            corners = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]) * size
            ends, radius = corners @ R.T + p, 0.0
        elif model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            ends, radius = np.array([p + size[1] * R[:, 2], p - size[1] * R[:, 2]]), float(size[0])
        else:
            raise ValueError(f"hand geom {model.geom(g).name!r} is neither a box nor a capsule")
        points += [in_hand(q) for q in ends]
        radii += [radius] * len(ends)
    return np.array(points), np.array(radii)
