"""Human grasp motion generator: synthetic demonstrations, independent of the VSG model.

A demonstration is a right hand (``grasp.humanhand``) reaching from a start pose to an object of the
catalog (``grasp.objects``), shaping and enclosing it with one of the twelve grasp types, then lifting
it a few centimetres, putting it back, releasing it and returning to the start:

* Start (on request, for a markerless tracker): the open hand, fingers extended and spread,
  held still (the tracker's initialisation, thesis §8.2: the palm visible and facing the camera,
  which the start pose is for), then the fingers relax before the reach.
* Grasp orientation: the annotated grasp turned about the object's vertical axis to face the start,
  or, given a viewpoint (the robot's eyes), the turn from the demonstrator's side that shows that
  viewpoint most fingertips (a ray test against the object and the hand's own segments).
* Transport: minimum-jerk (Flash & Hogan 1985) hand position and slerped orientation, so the hand
  speed is bell-shaped and zero at both ends; the path bows upwards and (away from the object)
  sideways by a random amount (path curvature differs between demonstrations), and late in the
  reach the hand is held off its approach line so it comes to the object from the grasp's side.
* Digits: after Smeets & Brenner (1999) each digit moves independently to its own contact point
  (the catalog's annotated contact, jittered by about a millimetre), arriving perpendicular to the
  surface: in the hand frame each fingertip heads for an approach point a couple of centimetres off
  its contact along the surface normal, then moves along the normal onto the contact (``digit_paths``,
  minimum-jerk legs). The hand thereby opens wider than the object; the maximum grip aperture
  exceeds the object by an amount that does not depend on it (aperture grows linearly with size)
  and its timing is set per demonstration to a sampled fraction (about two thirds) of the reach.
  In power (volar) grasps the fingers wrap around the object, where a perpendicular fingertip
  approach is impossible; there the digits open in joint space and close around the object
  (``_wrap_joint_path``). Digits are kept off the table the object rests on.
* The planned fingertip paths are turned into joint angles by the hand's inverse kinematics and the
  fingertips recomputed by forward kinematics, so the articulated hand and the fingertips agree.

Phase times follow the thesis's segmentation (§5.4.1): ``t_start`` (movement onset), ``t_pre`` (end
of preshape = maximum grip aperture), ``t_end`` (end of enclose, the hand at rest on the object);
then ``t_lift``, ``t_lifted``, ``t_place`` (object back on the table), ``t_release`` (fingers open)
and ``t_return`` (hand back at the start pose, end of the data).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation, Slerp

from grasp.humanhand import (
    FOREARM_LENGTH, FOREARM_RADIUS, MARKER_NAMES, PALM_HALF_LENGTH, PALM_HALF_THICKNESS, PALM_HALF_WIDTH, HumanHand,
)
from grasp.objects import GraspAnnotation, ObjectModel

PRESHAPE_MIN_FRACTION = 0.3
"""t_pre (end of preshape) is the maximum grip aperture after this fraction of the reach."""
LIFT_HEIGHT = 0.05
"""How far the object is lifted after the grasp, metres."""
HAND_SCALE_RANGE = (0.85, 1.15)
SPEED_RANGE = (0.25, 4.0)
HAND_APPROACH_DISTANCE = 0.06
"""How far off its final approach line (towards the object centre) the hand is late in the reach, metres."""
HAND_ARRIVAL = 0.9
"""Fraction of the reach after which only the final approach moves the hand."""
APPROACH_AMPLITUDE = 0.022
"""Peak outward displacement of a digit along its contact normal (reference hand, metres)."""
OPEN_HOLD_S = 0.8
"""How long the demonstration starts with the open hand held still (the tracker's initialisation, §8.2), s."""
RELAX_S = 0.8
"""Then the fingers relax from the open hand to the relaxed posture the reach starts from, s."""
STILL_BEFORE_REACH_S = 0.2
"""Least time the relaxed hand rests before the reach starts (so the onset of motion is the reach's), s."""
FACING_YAW_LIMIT = np.deg2rad(100.0)
"""Largest angle between the grasp's finger direction (horizontal) and the start → object direction
of a grasp turned towards a viewpoint: the hand still comes from the demonstrator's side."""


@dataclass(frozen=True)
class PhaseTimes:
    """Time stamps (seconds from the first sample) of the phases of one demonstration."""

    t_start: float
    t_pre: float
    t_end: float
    t_lift: float
    t_lifted: float
    t_place: float
    t_release: float
    t_return: float

    def as_dict(self) -> dict[str, float]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class HumanGraspMotion:
    """One synthetic grasp demonstration, sampled at ``rate_hz`` (world frame unless named ``_hand``).

    t (N,) s; hand_pose (N, 4, 4) pose of the hand frame; finger_joints (N, 20) rad in
    ``humanhand.JOINT_NAMES`` order; fingertips_world / fingertips_hand (N, 5, 3) fingertip sphere
    centres; markers (N, 8, 3) in ``marker_names`` order; object_pose (N, 4, 4) the object, which moves
    with the hand between ``t_lift`` and ``t_place``; grasp_pose (4, 4) the hand pose at ``t_end``;
    contacts_world (5, 3) the contact points used (rest fingertip positions for uninvolved digits);
    involved (5,) and volar as in the catalog annotation.
    """

    t: np.ndarray
    hand_pose: np.ndarray
    finger_joints: np.ndarray
    fingertips_world: np.ndarray
    fingertips_hand: np.ndarray
    markers: np.ndarray
    object_pose: np.ndarray
    grasp_pose: np.ndarray
    contacts_world: np.ndarray
    involved: np.ndarray
    volar: bool
    phases: PhaseTimes
    grasp_type: str
    object_id: str
    object_scale: float
    hand_scale: float
    hand_length: float
    speed: float
    seed: int
    rate_hz: float
    marker_names: tuple[str, ...] = MARKER_NAMES

    @property
    def hand_position(self) -> np.ndarray:
        return self.hand_pose[:, :3, 3]

    def index_at(self, time_s: float) -> int:
        """Index of the sample nearest to ``time_s``."""
        return int(np.clip(np.rint(time_s * self.rate_hz), 0, len(self.t) - 1))


@dataclass(frozen=True)
class MocapSample:
    """Marker trajectories as a motion-capture system would record them (gaps are NaN)."""

    t: np.ndarray
    markers: np.ndarray
    marker_names: tuple[str, ...]
    rate_hz: float


@dataclass(frozen=True)
class StereoSample:
    """Hand (blob centre) and fingertip positions as the markerless stereo tracker would see them."""

    t: np.ndarray
    hand_position: np.ndarray
    fingertips: np.ndarray
    rate_hz: float


# ---------------------------------------------------------------------------------- profiles
def minimum_jerk(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk position profile s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ on τ ∈ [0, 1] (clipped outside)."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau ** 2)


def _bump(tau: np.ndarray) -> np.ndarray:
    """64 τ³ (1 − τ)³: peak 1 at τ = 1/2, zero with zero velocity and acceleration at both ends."""
    tau = np.clip(tau, 0.0, 1.0)
    return 64.0 * tau ** 3 * (1.0 - tau) ** 3


def _late_bump(tau: np.ndarray) -> np.ndarray:
    """τ⁸ (1 − τ)⁴ normalised to peak 1 at τ = 2/3: the hand's approach offset."""
    tau = np.clip(tau, 0.0, 1.0)
    peak = 2.0 / 3.0
    return tau ** 8 * (1.0 - tau) ** 4 / (peak ** 8 * (1.0 - peak) ** 4)


def grip_aperture(fingertips: np.ndarray, involved: np.ndarray) -> np.ndarray:
    """Distance (...,) from the thumb to the virtual finger (mean of the involved fingers), metres."""
    fingers = np.asarray(involved, bool).copy()
    fingers[0] = False
    virtual_finger = fingertips[..., fingers, :].mean(axis=-2)
    return np.linalg.norm(fingertips[..., 0, :] - virtual_finger, axis=-1)


def palm_gap(hand: HumanHand, obj: ObjectModel, hand_in_object: np.ndarray) -> float:
    """Smallest distance (metres, negative = penetrating) from the volar face of the palm (a
    rectangle at x = palm half thickness) to the object; the hand pose is in the object frame."""
    y, z = np.meshgrid(np.linspace(-1, 1, 9) * PALM_HALF_WIDTH, np.linspace(-1, 1, 9) * PALM_HALF_LENGTH)
    face = np.stack([np.full(y.size, PALM_HALF_THICKNESS), y.ravel(), z.ravel()], axis=1) * hand.scale
    points = face @ hand_in_object[:3, :3].T + hand_in_object[:3, 3]
    return float(obj.signed_distance(points).min())


# ---------------------------------------------------------------------------------- validation
def _check_pose(pose: np.ndarray, name: str) -> np.ndarray:
    pose = np.asarray(pose, float)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise ValueError(f"{name} must be a finite 4x4 matrix, got shape {pose.shape}")
    rot = pose[:3, :3]
    if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0.0 \
            or not np.allclose(pose[3], [0, 0, 0, 1]):
        raise ValueError(f"{name} must be a rigid transform (orthonormal rotation, last row 0 0 0 1)")
    return pose


def _rot_z(angle: float) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = Rotation.from_rotvec([0.0, 0.0, angle]).as_matrix()
    return t


def _symmetric_yaw(obj: ObjectModel, annotation: GraspAnnotation, object_pose: np.ndarray,
                   hand_start: np.ndarray, snap: bool = True) -> float:
    """Rotation about the object's z axis (a symmetry of the object) that turns the annotated grasp
    so the hand approaches from the side of its start position (fingers pointing away from it);
    ``snap=False`` gives the exact turn, not rounded to a box's symmetries."""
    to_object = np.linalg.inv(object_pose)
    start_in_object = to_object[:3, :3] @ hand_start[:3, 3] + to_object[:3, 3]
    wanted = -start_in_object[:2]
    fingers = annotation.hand_pose[:3, 2][:2]
    if np.linalg.norm(wanted) < 1e-6 or np.linalg.norm(fingers) < 1e-6:
        return 0.0
    yaw = np.arctan2(wanted[1], wanted[0]) - np.arctan2(fingers[1], fingers[0])
    if snap and obj.shape == "box":
        half = obj.dimensions["half_extents"]
        step = np.pi / 2.0 if np.isclose(half[0], half[1]) else np.pi
        yaw = step * np.round(yaw / step)
    return float(yaw)


def _tips_in_sight(hand: HumanHand, obj: ObjectModel, hand_in_object: np.ndarray, q: np.ndarray,
                   viewpoint: np.ndarray) -> np.ndarray:
    """Which fingertips (5,) bool of the hand posed at ``hand_in_object`` with joints ``q`` a camera at
    ``viewpoint`` (object frame) sees: the line from the fingertip sphere to the viewpoint misses the
    object and the rest of the hand (palm box, forearm, the other phalanges and fingertips)."""
    kin = hand.forward(q)
    ends = np.concatenate([kin.joint_positions[:, 1:], kin.fingertips[:, None]], axis=1)
    starts = kin.joint_positions.reshape(15, 3)
    ends = ends.reshape(15, 3)
    radii = np.array([r for d in hand.digits for r in d.segment_radii])
    forearm = np.array([hand.wrist_position, hand.wrist_position - [0.0, 0.0, FOREARM_LENGTH * hand.scale]])
    starts = np.vstack([starts, forearm[:1], kin.fingertips])
    ends = np.vstack([ends, forearm[1:], kin.fingertips])
    radii = np.concatenate([radii, [FOREARM_RADIUS * hand.scale], hand.tip_radii])
    own_distal = np.zeros((5, len(radii)), bool)
    own_distal[np.arange(5), 3 * np.arange(5) + 2] = True
    own_distal[np.arange(5), 16 + np.arange(5)] = True
    to_object = hand_in_object[:3, :3], hand_in_object[:3, 3]
    view_hand = to_object[0].T @ (np.asarray(viewpoint, float) - to_object[1])
    tips = kin.fingertips
    rays = view_hand - tips
    length = np.linalg.norm(rays, axis=1)
    s = np.linspace(0.0, 1.0, 80)[None, :] * np.minimum(length, 0.5)[:, None] + 1.2 * hand.tip_radii[:, None]
    points = tips[:, None] + s[..., None] * (rays / length[:, None])[:, None]              # (5, S, 3)
    segment = ends - starts
    u = np.einsum("tsk,ck->tsc", points, segment) - np.einsum("ck,ck->c", starts, segment)
    u = np.clip(u / np.maximum(np.einsum("ck,ck->c", segment, segment), 1e-12), 0.0, 1.0)
    nearest = starts + u[..., None] * segment                                                 # (5, S, C, 3)
    inside = np.linalg.norm(points[:, :, None] - nearest, axis=-1) < radii
    inside &= ~own_distal[:, None, :]
    half = np.array([PALM_HALF_THICKNESS, PALM_HALF_WIDTH, PALM_HALF_LENGTH]) * hand.scale
    in_palm = np.all(np.abs(points) < half, axis=-1)
    in_object = obj.signed_distance(points.reshape(-1, 3) @ to_object[0].T + to_object[1]).reshape(points.shape[:2]) < 0
    return ~(inside.any(axis=2) | in_palm | in_object).any(axis=1)


VIEW_SAMPLES = (0.5, 0.7, 0.85, 1.0)
"""Fractions of the reach at which :func:`_viewed_yaws` counts the fingertips in sight."""
INVOLVED_SIGHT_WEIGHT = 3
"""What a fingertip in sight counts for when it is involved in the grasp (an uninvolved one counts
1): the contacting digits carry the grasp, so the demonstrator shows those first (thesis §8.2). With
equal counts a tripod on a cylinder was shown with its ring and little finger in sight and the thumb
and index hidden behind the object as they closed."""
VIEWED_TRIES = 3
"""How many of the best viewed turns :func:`generate_demonstration` synthesises; it keeps the one
whose reach shows the viewpoint most fingertips (else, if every one passes into the object, it
faces the start)."""
REACH_PENETRATION_LIMIT = 0.002
"""Deepest a fingertip may pass into the object during a viewed demonstration's reach, metres."""


def _viewed_yaws(hand: HumanHand, obj: ObjectModel, annotation: GraspAnnotation, object_pose: np.ndarray,
                 hand_start: np.ndarray, viewpoint: np.ndarray) -> np.ndarray:
    """Rotations about the object's z axis (symmetries of the object) that turn the annotated grasp
    so the hand still comes from the demonstrator's side (fingers at most FACING_YAW_LIMIT away from
    the start → object direction), best first: most fingertips seen by a camera at ``viewpoint``
    (world; :func:`_tips_in_sight`, weighted by :func:`_sight_score`) in the second half of the reach
    (at VIEW_SAMPLES, hand pose and digits interpolated from the start to the grasp), ties by nearness
    to facing the start."""
    facing = _symmetric_yaw(obj, annotation, object_pose, hand_start, snap=False)
    if obj.shape == "box":
        half = obj.dimensions["half_extents"]
        step = np.pi / 2.0 if np.isclose(half[0], half[1]) else np.pi
        candidates = np.arange(-np.pi, np.pi - 1e-9, step) + step * np.round(facing / step)
    else:
        candidates = facing + np.deg2rad(np.arange(-100.0, 101.0, 10.0))
    deviation = np.abs((candidates - facing + np.pi) % (2.0 * np.pi) - np.pi)
    keep = deviation <= FACING_YAW_LIMIT + 1e-9
    candidates, deviation = candidates[keep], deviation[keep]
    to_object = np.linalg.inv(object_pose)
    view = to_object[:3, :3] @ np.asarray(viewpoint, float) + to_object[:3, 3]
    start = to_object @ hand_start
    rest = hand.rest_posture()
    uninvolved_q, _ = hand.inverse(annotation.rest_positions_hand * hand.scale)
    scores = []
    for yaw in candidates:
        turned = _rotate_annotation(annotation, yaw)
        normals = obj.surface_normal(turned.contacts)
        targets = turned.contacts + hand.tip_radii[:, None] * normals
        to_hand = np.linalg.inv(turned.hand_pose)
        final_q, _ = hand.inverse(targets @ to_hand[:3, :3].T + to_hand[:3, 3])
        final_q = np.where(np.repeat(annotation.involved, 4), final_q, uninvolved_q)
        score = 0
        for tau in VIEW_SAMPLES:
            pose = _slerp_poses(start, turned.hand_pose, minimum_jerk(np.array(tau / HAND_ARRIVAL)))
            q = rest + minimum_jerk(np.array(tau)) * (final_q - rest)
            score += _sight_score(_tips_in_sight(hand, obj, pose, q, view), annotation.involved)
        scores.append(score)
    return candidates[np.lexsort((deviation, -np.asarray(scores)))]


def _sight_score(in_sight: np.ndarray, involved: np.ndarray) -> int:
    """Fingertips in sight (5,) bool, each involved one counting INVOLVED_SIGHT_WEIGHT, the others 1."""
    weights = np.where(np.asarray(involved, bool), INVOLVED_SIGHT_WEIGHT, 1)
    return int(weights[np.asarray(in_sight, bool)].sum())


def _rotate_annotation(a: GraspAnnotation, yaw: float) -> GraspAnnotation:
    rz = _rot_z(yaw)
    return GraspAnnotation(a.grasp_type, rz @ a.hand_pose, a.contacts @ rz[:3, :3].T, a.involved, a.volar)


def _jitter_contacts(obj: ObjectModel, a: GraspAnnotation, rng: np.random.Generator,
                     sigma_m: float) -> np.ndarray:
    contacts = a.contacts.copy()
    idx = np.flatnonzero(a.involved)
    if sigma_m > 0.0:
        normals = obj.surface_normal(contacts[idx])
        offset = rng.normal(0.0, sigma_m, (len(idx), 3))
        offset -= np.sum(offset * normals, axis=1, keepdims=True) * normals
        contacts[idx] = obj.closest_surface_point(contacts[idx] + offset)
    return contacts


def _contacts_above_table(obj: ObjectModel, involved: np.ndarray, contacts: np.ndarray,
                          tip_radii: np.ndarray) -> np.ndarray:
    """Raise contacts (object frame) whose fingertip would sit lower than TABLE_CLEARANCE + 2 mm above
    the table the object rests on, moving them up along the surface."""
    contacts = contacts.copy()
    for _ in range(3):
        normals = obj.surface_normal(contacts)
        tip_z = contacts[:, 2] + tip_radii * normals[:, 2]
        floor = -obj.rest_height + tip_radii + TABLE_CLEARANCE + 0.002
        low = involved & (tip_z < floor)
        if not low.any():
            break
        raised = contacts[low] + np.column_stack([np.zeros((low.sum(), 2)), (floor - tip_z)[low]])
        contacts[low] = obj.closest_surface_point(raised)
    return contacts


def _place_hand(hand: HumanHand, obj: ObjectModel, a: GraspAnnotation, tip_targets: np.ndarray) -> np.ndarray:
    """Hand pose (object frame) for this hand size and these contacts: the annotated orientation, and
    the position that lets every involved fingertip reach its target (Levenberg–Marquardt on the
    inverse-kinematics error), starting from the position that matches the reference hand scaled by
    the hand size and staying close to it; a volar grasp keeps its palm on the surface, a non-volar
    one keeps it off."""
    annotated = a.hand_pose[:3, :3]
    idx = np.flatnonzero(a.involved)
    reference = a.rest_positions_hand[idx] * hand.scale
    start = np.mean(a.contacts[idx] - reference @ annotated.T, axis=0)

    def pose_of(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return Rotation.from_rotvec(x[3:]).as_matrix() @ annotated, x[:3]

    def residual(x: np.ndarray) -> np.ndarray:
        rot, position = pose_of(x)
        targets = (tip_targets - position) @ rot
        q, _ = hand.inverse(targets)
        reach_error = (hand.fingertips(q) - targets)[idx].ravel()
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = rot, position
        gap = palm_gap(hand, obj, pose)
        palm = gap if a.volar else min(gap - 0.004, 0.0)
        return np.concatenate([reach_error, [3.0 * palm], 0.05 * (position - start), 0.01 * x[3:]])

    solution = least_squares(residual, np.concatenate([start, np.zeros(3)]), method="trf", max_nfev=60,
                             x_scale=np.array([0.01, 0.01, 0.01, 0.1, 0.1, 0.1]))
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = pose_of(solution.x)
    return pose


def _reachable_contacts(hand: HumanHand, obj: ObjectModel, hand_in_object: np.ndarray, involved: np.ndarray,
                        contacts: np.ndarray, normals: np.ndarray, tip_targets: np.ndarray):
    """Move a contact the placed hand cannot reach to the surface point nearest to where the digit
    does get (a person puts the finger where it fits); returns contacts, normals and fingertip targets."""
    contacts, normals, tip_targets = contacts.copy(), normals.copy(), tip_targets.copy()
    to_hand = np.linalg.inv(hand_in_object)
    for _ in range(3):
        q, error = hand.inverse(tip_targets @ to_hand[:3, :3].T + to_hand[:3, 3])
        off = involved & (error > 2e-4)
        if not off.any():
            break
        reached = hand.fingertips(q)[off] @ hand_in_object[:3, :3].T + hand_in_object[:3, 3]
        contacts[off] = obj.closest_surface_point(reached)
        normals[off] = obj.surface_normal(contacts[off])
        tip_targets[off] = contacts[off] + hand.tip_radii[off, None] * normals[off]
    return contacts, normals, tip_targets


REST_FLEXIONS = ((1.35, 1.5), (0.5, 0.6), (-0.2, 0.2))
"""Alternative (MCP, PIP) postures of an uninvolved finger that does not fit its annotated rest."""


def _digit_clearance(hand: HumanHand, obj: ObjectModel, hand_in_object: np.ndarray, q: np.ndarray,
                     digit: int) -> float:
    kin = hand.forward(q)
    points = np.vstack([kin.joint_positions[digit, 1:], kin.fingertips[digit][None]])
    radii = np.array([hand.digits[digit].segment_radii[1], hand.digits[digit].segment_radii[2],
                      hand.digits[digit].tip_radius])
    world = points @ hand_in_object[:3, :3].T + hand_in_object[:3, 3]
    return float(np.min(obj.signed_distance(world) - radii))


def _clear_rest_postures(hand: HumanHand, obj: ObjectModel, hand_in_object: np.ndarray, involved: np.ndarray,
                         q: np.ndarray) -> np.ndarray:
    """Keep every uninvolved digit at least 3 mm off the object: if its annotated rest posture
    (transferred to this hand and object size) touches, curl it in or stretch it out instead."""
    q = q.copy()
    for digit in np.flatnonzero(~involved):
        k = 4 * digit
        for flexion in ((q[k + 1], q[k + 2]),) + REST_FLEXIONS:
            q[k + 1: k + 3] = flexion
            q = hand.clip(q)
            if _digit_clearance(hand, obj, hand_in_object, q, digit) > 0.003:
                break
    return q


def _slerp_poses(start: np.ndarray, end: np.ndarray, s: np.ndarray) -> np.ndarray:
    rots = Rotation.from_matrix(np.stack([start[:3, :3], end[:3, :3]]))
    out = np.zeros(s.shape + (4, 4))
    out[..., :3, :3] = Slerp([0.0, 1.0], rots)(np.clip(s, 0.0, 1.0)).as_matrix()
    out[..., :3, 3] = start[:3, 3] + s[..., None] * (end[:3, 3] - start[:3, 3])
    out[..., 3, 3] = 1.0
    return out


def _transport(start: np.ndarray, end: np.ndarray, tau: np.ndarray, bow: np.ndarray,
               approach: np.ndarray | None = None) -> np.ndarray:
    """Minimum-jerk pose interpolation with the path bowed by ``bow`` (3,) metres at mid-movement.

    With ``approach`` (3,), the hand arrives moving along that vector: the transport along the path
    is done at τ = HAND_ARRIVAL, and the part of the approach vector across the path is added as a
    late offset −a·``_late_bump``(τ) that fades out at τ = 1. This keeps the speed profile
    single-peaked and brings the open hand to the object from its approach side, so the digits close
    onto the object only once the hand is (nearly) there.
    """
    arrival = 1.0 if approach is None else HAND_ARRIVAL
    poses = _slerp_poses(start, end, minimum_jerk(tau / arrival))
    poses[..., :3, 3] += _bump(tau / arrival)[..., None] * bow
    if approach is not None:
        path = end[:3, 3] - start[:3, 3]
        path = path / max(np.linalg.norm(path), 1e-9)
        across = approach - np.dot(approach, path) * path
        poses[..., :3, 3] -= _late_bump(tau)[..., None] * across
    return poses


def _bow_vector(start: np.ndarray, end: np.ndarray, rng: np.random.Generator, distance: float,
                away: np.ndarray) -> np.ndarray:
    """Upward arc over the table plus a random sideways bow, perpendicular to the path; the sideways
    part bows to the side of ``away`` (away from the object), so the open hand passes clear of it."""
    direction = (end[:3, 3] - start[:3, 3]) / max(distance, 1e-9)
    up = np.array([0.0, 0.0, 1.0]) - direction[2] * direction
    side = np.cross(direction, up)
    up /= max(np.linalg.norm(up), 1e-9)
    side /= max(np.linalg.norm(side), 1e-9)
    if np.dot(side, away) < 0.0:
        side = -side
    return distance * (rng.uniform(0.08, 0.18) * up + abs(rng.normal(0.0, 0.06)) * side)


# ---------------------------------------------------------------------------------- generator
def generate_demonstration(grasp_type: str, obj: ObjectModel, object_pose: np.ndarray,
                           hand_start_pose: np.ndarray, hand_scale: float = 1.0, speed: float = 1.0,
                           seed: int = 0, rate_hz: float = 100.0,
                           viewpoint: np.ndarray | None = None, open_hand_start: bool = False) -> HumanGraspMotion:
    """Synthesise one demonstration of ``grasp_type`` on ``obj`` (see the module docstring).

    ``object_pose`` and ``hand_start_pose`` are world poses (4×4) of the object and the hand frame;
    ``hand_scale`` sizes the hand (0.85–1.15 of the 0.19 m reference hand); ``speed`` scales the pace
    (1 = natural, about a second for a 40 cm reach); ``seed`` draws the demonstration's variability
    (pace, path curvature, contact jitter, timing of the maximum aperture). The same arguments give
    the same motion. The object is taken to rest upright on a table (its z axis up, the table top
    ``obj.rest_height`` below its centre), which the digits keep clear of; the annotated grasp is
    turned about the object's z axis (a symmetry of every catalog shape) to face the start pose,
    or, with a ``viewpoint`` (world point, e.g. the robot's eyes), to the turn from the
    demonstrator's side that shows the camera there most fingertips (:func:`_viewed_yaws`) and
    whose reach keeps the fingertips out of the object (REACH_PENETRATION_LIMIT; else facing).
    With ``open_hand_start`` the demonstration starts with the open hand (``HumanHand.open_posture``)
    held still for OPEN_HOLD_S, as a markerless tracker needs to initialise (§8.2; the start pose
    should show the camera the palm), then the fingers relax for RELAX_S and, after
    STILL_BEFORE_REACH_S, the reach begins; without, the relaxed hand rests about 0.3 s.
    Raises ValueError for a grasp type the object has no annotation for or malformed arguments.
    """
    if grasp_type not in obj.grasps:
        raise ValueError(f"grasp type {grasp_type!r} is not annotated for {obj.object_id}; "
                         f"applicable: {obj.grasp_types}")
    object_pose = _check_pose(object_pose, "object_pose")
    hand_start_pose = _check_pose(hand_start_pose, "hand_start_pose")
    if not HAND_SCALE_RANGE[0] - 1e-9 <= hand_scale <= HAND_SCALE_RANGE[1] + 1e-9:
        raise ValueError(f"hand_scale must be in {HAND_SCALE_RANGE}, got {hand_scale!r}")
    if not SPEED_RANGE[0] <= speed <= SPEED_RANGE[1]:
        raise ValueError(f"speed must be in {SPEED_RANGE}, got {speed!r}")
    if not 10.0 <= rate_hz <= 2000.0:
        raise ValueError(f"rate_hz must be in [10, 2000], got {rate_hz!r}")
    base = obj.grasps[grasp_type]
    facing = _symmetric_yaw(obj, base, object_pose, hand_start_pose)
    args = (grasp_type, obj, object_pose, hand_start_pose, hand_scale, speed, seed, rate_hz, open_hand_start)
    if viewpoint is None:
        return _synthesise(*args, facing)
    viewpoint = np.asarray(viewpoint, float)
    if viewpoint.shape != (3,) or not np.all(np.isfinite(viewpoint)):
        raise ValueError(f"viewpoint must be three finite coordinates, got {viewpoint!r}")
    hand = HumanHand(hand_scale)
    view = np.linalg.inv(object_pose) @ np.append(viewpoint, 1.0)
    best, best_seen = None, -1
    for yaw in _viewed_yaws(hand, obj, base, object_pose, hand_start_pose, viewpoint)[:VIEWED_TRIES]:
        motion = _synthesise(*args, yaw)
        if reach_penetration(obj, motion) > REACH_PENETRATION_LIMIT:
            continue
        seen = _reach_tips_in_sight(hand, obj, motion, view[:3])
        if seen > best_seen:
            best, best_seen = motion, seen
    return best if best is not None else _synthesise(*args, facing)


def _reach_tips_in_sight(hand: HumanHand, obj: ObjectModel, motion: HumanGraspMotion, view: np.ndarray) -> int:
    """Fingertips in sight (:func:`_tips_in_sight`) of a camera at ``view`` (object frame), weighted by
    :func:`_sight_score`, summed over every fifth sample from Tstart to Tend."""
    to_object = np.linalg.inv(motion.object_pose[0])
    frames = range(motion.index_at(motion.phases.t_start), motion.index_at(motion.phases.t_end) + 1, 5)
    return sum(_sight_score(_tips_in_sight(hand, obj, to_object @ motion.hand_pose[i], motion.finger_joints[i], view),
                            motion.involved) for i in frames)


def reach_penetration(obj: ObjectModel, motion: HumanGraspMotion) -> float:
    """Deepest penetration (metres, ≥ 0) of a fingertip sphere into the object from the start to Tend."""
    end = motion.index_at(motion.phases.t_end)
    to_object = np.linalg.inv(motion.object_pose[0])
    tips = motion.fingertips_world[: end + 1] @ to_object[:3, :3].T + to_object[:3, 3]
    gaps = obj.signed_distance(tips) - HumanHand(motion.hand_scale).tip_radii
    return float(max(0.0, -gaps.min()))


def _synthesise(grasp_type: str, obj: ObjectModel, object_pose: np.ndarray, hand_start_pose: np.ndarray,
                hand_scale: float, speed: float, seed: int, rate_hz: float, open_hand_start: bool,
                yaw: float) -> HumanGraspMotion:
    """The demonstration of :func:`generate_demonstration` (checked arguments) with the annotated grasp
    turned by ``yaw`` about the object's z axis."""
    rng = np.random.default_rng(seed)
    hand = HumanHand(hand_scale)

    # -- where the hand and the digits go (object frame, then world)
    annotation = _rotate_annotation(obj.grasps[grasp_type], yaw)
    contacts = _jitter_contacts(obj, annotation, rng, sigma_m=0.0015 * obj.scale)
    contacts = _contacts_above_table(obj, annotation.involved, contacts, HumanHand(hand_scale).tip_radii)
    involved = annotation.involved
    normals = np.zeros((5, 3))
    normals[involved] = obj.surface_normal(contacts[involved])
    tip_targets = contacts + hand.tip_radii[:, None] * normals
    grasp_in_object = _place_hand(hand, obj, annotation, tip_targets)
    contacts, normals, tip_targets = _reachable_contacts(hand, obj, grasp_in_object, involved,
                                                         contacts, normals, tip_targets)
    grasp_pose = object_pose @ grasp_in_object
    to_hand = np.linalg.inv(grasp_in_object)
    targets_hand = tip_targets @ to_hand[:3, :3].T + to_hand[:3, 3]
    normals_hand = normals @ to_hand[:3, :3].T

    # -- timing
    distance = float(np.linalg.norm(grasp_pose[:3, 3] - hand_start_pose[:3, 3]))
    pace = speed * rng.uniform(0.85, 1.15)
    reach_s = (0.75 + 1.0 * distance) / pace
    t_start = (OPEN_HOLD_S + RELAX_S + STILL_BEFORE_REACH_S if open_hand_start else 0.3) + rng.uniform(0.0, 0.1)
    t_end = t_start + reach_s
    t_lift = t_end + 0.3 / pace
    t_lifted = t_lift + 0.7 / pace
    t_place = t_lifted + 0.3 / pace + 0.7 / pace
    t_release = t_place + 0.4 / pace
    t_return = t_release + (0.6 + 1.0 * distance) / pace
    n = int(np.floor((t_return + 0.2) * rate_hz)) + 1
    t = np.arange(n) / rate_hz

    # -- hand transport
    away = grasp_pose[:3, 3] - object_pose[:3, 3]
    bow = _bow_vector(hand_start_pose, grasp_pose, rng, distance, away)
    hand_pose = np.repeat(hand_start_pose[None], n, axis=0)
    reach = (t >= t_start) & (t <= t_end)
    tau = (t[reach] - t_start) / reach_s
    approach = object_pose[:3, 3] - grasp_pose[:3, 3]
    approach = HAND_APPROACH_DISTANCE * approach / max(np.linalg.norm(approach), 1e-9)
    hand_pose[reach] = _transport(hand_start_pose, grasp_pose, tau, bow, approach)
    lifted_pose = grasp_pose.copy()
    lifted_pose[2, 3] += LIFT_HEIGHT
    hold = t > t_end
    hand_pose[hold] = grasp_pose
    lift = (t > t_lift) & (t <= t_lifted)
    hand_pose[lift] = _transport(grasp_pose, lifted_pose, (t[lift] - t_lift) / (t_lifted - t_lift), np.zeros(3))
    up = (t > t_lifted) & (t <= t_place)
    put_back = (t - t_lifted - 0.3 / pace) / (0.7 / pace)
    hand_pose[up] = _transport(lifted_pose, grasp_pose, put_back[up], np.zeros(3))
    back = t > t_release
    return_bow = _bow_vector(grasp_pose, hand_start_pose, rng, distance, away)
    hand_pose[back] = _transport(grasp_pose, hand_start_pose, (t[back] - t_release) / (t_return - t_release),
                                 return_bow)
    object_poses = np.repeat(object_pose[None], n, axis=0)
    carried = (t > t_lift) & (t <= t_place)
    object_poses[carried] = hand_pose[carried] @ (np.linalg.inv(grasp_pose) @ object_pose)

    # -- digits (hand frame): Smeets & Brenner paths for involved digits, joint blend for the others
    rest = hand.rest_posture()
    rest_tips = hand.fingertips(rest)
    amplitude = APPROACH_AMPLITUDE * hand_scale * rng.uniform(0.85, 1.15)
    mga_fraction = float(np.clip(rng.normal(0.67, 0.03), 0.58, 0.76))
    tau_all = np.clip((t - t_start) / reach_s, 0.0, 1.0)
    amplitude, centre = _digit_timing(rest_tips, targets_hand, normals_hand, involved, amplitude, mga_fraction)
    q, _ = hand.inverse(digit_paths(rest_tips, targets_hand, normals_hand, tau_all, amplitude, centre))
    table_z = object_pose[2, 3] - obj.rest_height
    final_q, _ = hand.inverse(targets_hand)
    opening = _table_safe_opening(hand, final_q, grasp_pose, table_z)
    if annotation.volar:
        q = _wrap_joint_path(hand, rest, final_q, opening, tau_all, mga_fraction)
    grasp_rest_q = _clear_rest_postures(hand, obj, grasp_in_object, involved,
                                        hand.inverse(annotation.rest_positions_hand * hand_scale)[0])
    blend = minimum_jerk(tau_all)[:, None]
    for digit in np.flatnonzero(~involved):
        cols = slice(4 * digit, 4 * digit + 4)
        q[:, cols] = rest[cols] + blend * (grasp_rest_q[cols] - rest[cols])
    grasp_q = q[np.searchsorted(t, t_end, side="right") - 1].copy()
    q[t > t_end] = grasp_q
    open_q = _release_posture(hand, grasp_q, targets_hand, normals_hand, amplitude, involved, annotation.volar,
                              opening)
    release = (t > t_place) & (t <= t_release)
    s_rel = minimum_jerk((t[release] - t_place) / (t_release - t_place))[:, None]
    q[release] = grasp_q + s_rel * (open_q - grasp_q)
    s_ret = minimum_jerk((t[back] - t_release) / (t_return - t_release))[:, None]
    q[back] = open_q + s_ret * (rest - open_q)
    q = _keep_above_table(hand, hand.clip(q), hand_pose, grasp_q, table_z, rate_hz)
    if open_hand_start:
        relaxed = q[0].copy()
        s_relax = minimum_jerk((t - OPEN_HOLD_S) / RELAX_S)[:, None]
        initial = t < t_start
        q[initial] = hand.open_posture() + s_relax[initial] * (relaxed - hand.open_posture())

    tips_hand = hand.fingertips(q)
    late = reach & (t >= t_start + PRESHAPE_MIN_FRACTION * reach_s)
    i_pre = int(np.argmax(grip_aperture(tips_hand[late], involved))) + int(np.argmax(late))
    tips_world = np.einsum("nij,nkj->nki", hand_pose[:, :3, :3], tips_hand) + hand_pose[:, None, :3, 3]
    markers_hand = hand.markers(q)
    markers = np.einsum("nij,nkj->nki", hand_pose[:, :3, :3], markers_hand) + hand_pose[:, None, :3, 3]
    contacts_world = contacts @ object_pose[:3, :3].T + object_pose[:3, 3]
    contacts_world[~involved] = tips_world[np.searchsorted(t, t_end, side="right") - 1][~involved]
    phases = PhaseTimes(t_start=t_start, t_pre=float(t[i_pre]), t_end=t_end, t_lift=t_lift,
                        t_lifted=t_lifted, t_place=t_place, t_release=t_release, t_return=t_return)
    return HumanGraspMotion(
        t=t, hand_pose=hand_pose, finger_joints=q, fingertips_world=tips_world,
        fingertips_hand=tips_hand, markers=markers, object_pose=object_poses, grasp_pose=grasp_pose,
        contacts_world=contacts_world, involved=involved.copy(), volar=annotation.volar,
        phases=phases, grasp_type=grasp_type, object_id=obj.object_id, object_scale=obj.scale,
        hand_scale=hand.scale, hand_length=hand.length, speed=speed, seed=seed, rate_hz=rate_hz,
    )


WRAP_OPENING = np.array([0.0, 0.9, 0.8, 0.8 * 2.0 / 3.0])
"""Flexion (abduction, proximal, middle, distal) a finger opens by from its final power-grasp posture."""
THUMB_OPENING = np.array([0.0, 1.5, 1.2, 1.2])
"""The thumb opens fully (to its extension limits) in a power grasp's preshape."""


TABLE_CLEARANCE = 0.002
"""Smallest distance (metres) a digit keeps from the table top."""


def _digit_table_clearance(hand: HumanHand, q: np.ndarray, hand_pose: np.ndarray, table_z: float) -> np.ndarray:
    """Lowest point of each digit's middle and distal phalanx above the table, (N, 5) metres."""
    kin = hand.forward(q)
    points = np.concatenate([kin.joint_positions[:, :, 1:], kin.fingertips[:, :, None]], axis=2)
    radii = np.array([[d.segment_radii[1], d.segment_radii[2], d.tip_radius] for d in hand.digits])
    z = np.einsum("nj,nkpj->nkp", hand_pose[:, 2, :3], points) + hand_pose[:, None, None, 2, 3]
    return np.min(z - table_z - radii, axis=2)


def _keep_above_table(hand: HumanHand, q: np.ndarray, hand_pose: np.ndarray, grasp_q: np.ndarray,
                      table_z: float, rate_hz: float) -> np.ndarray:
    """Hold a digit that would dip into the table (the object is assumed to rest on it) back
    towards its grasp posture, just as far as needed, smoothed over time so the motion stays smooth."""
    blends = np.linspace(0.0, 1.0, 11)
    needed = np.zeros(q.shape[:1] + (5,))
    low = _digit_table_clearance(hand, q, hand_pose, table_z) < TABLE_CLEARANCE
    if not low.any():
        return q
    for beta in blends[::-1]:
        trial = hand.couple(q + beta * (grasp_q - q))
        clear = _digit_table_clearance(hand, trial, hand_pose, table_z) >= TABLE_CLEARANCE
        needed = np.where(low & clear, beta, needed)
    window = max(3, int(0.08 * rate_hz))
    needed = gaussian_filter1d(maximum_filter1d(needed, size=2 * window + 1, axis=0), sigma=window / 2.0, axis=0)
    beta = np.repeat(np.clip(needed, 0.0, 1.0), 4, axis=1)
    return hand.couple(q + beta * (grasp_q - q))


def _table_safe_opening(hand: HumanHand, final_q: np.ndarray, grasp_pose: np.ndarray,
                        table_z: float) -> np.ndarray:
    """Per-joint opening (20,) of a power grasp's preshape: THUMB_OPENING / WRAP_OPENING, reduced for
    a digit that, opened at the grasp pose, would reach into the table."""
    full = np.concatenate([THUMB_OPENING] + [WRAP_OPENING] * 4)
    factors = np.linspace(1.0, 0.0, 9)
    trials = hand.clip(final_q[None] - factors[:, None] * full[None])
    clear = _digit_table_clearance(hand, trials, np.repeat(grasp_pose[None], len(factors), axis=0),
                                   table_z) >= TABLE_CLEARANCE
    chosen = np.array([factors[np.argmax(clear[:, d])] if clear[:, d].any() else 0.0 for d in range(5)])
    return full * np.repeat(chosen, 4)


def _release_posture(hand: HumanHand, grasp_q: np.ndarray, targets: np.ndarray, normals: np.ndarray,
                     amplitude: float, involved: np.ndarray, volar: bool, opening: np.ndarray) -> np.ndarray:
    """Joint angles the digits open to when they let go: each involved digit backs off its contact
    along the surface normal (the reverse of its approach); fingers wrapped around the object in a
    power grasp open their joints by half the (table-safe) preshape opening instead."""
    if volar:
        return hand.clip(grasp_q - 0.5 * opening)
    backed_off, _ = hand.inverse(targets + amplitude * normals)
    return hand.clip(np.where(np.repeat(involved, 4), backed_off, grasp_q))


def _wrap_joint_path(hand: HumanHand, rest: np.ndarray, final: np.ndarray, opening: np.ndarray,
                     tau: np.ndarray, fraction: float) -> np.ndarray:
    """Digit joint angles (len(tau), 20) for a power (volar) grasp.

    The perpendicular fingertip approach of Smeets & Brenner cannot reach contacts on the far side
    of an object the fingers wrap around, so in power grasps the four fingers open during the reach
    to their final posture less the ``opening`` flexion (widest at ``fraction`` of the reach; wider for a
    larger object, whose final posture is more open), then close around the object in joint space,
    mostly in the last part of the reach once the palm has arrived; the thumb does the same.
    """
    open_q = hand.clip(final - opening)
    q = np.empty((len(tau), len(rest)))
    preshape = tau <= fraction
    s_open = minimum_jerk(tau[preshape] / fraction)[:, None]
    q[preshape] = rest + s_open * (open_q - rest)
    s_close = minimum_jerk(((tau[~preshape] - fraction) / (1.0 - fraction)) ** 1.5)[:, None]
    q[~preshape] = open_q + s_close * (final - open_q)
    return hand.couple(q)


def digit_paths(rest_tips: np.ndarray, targets: np.ndarray, normals: np.ndarray, tau: np.ndarray,
                amplitude: float, centre: float) -> np.ndarray:
    """Fingertip paths (len(tau), 5, 3) in the hand frame after Smeets & Brenner (1999).

    Each digit heads for its approach point, ``amplitude`` off its contact along the surface normal,
    reaching it at τ = centre + 0.1, and from τ = centre − 0.1 on it moves along the normal onto the
    contact; both legs follow minimum-jerk profiles, so the digit arrives perpendicular to the
    surface with zero velocity, and the grip is widest around τ = centre.
    """
    approach_points = targets + amplitude * normals
    to_point = minimum_jerk(tau / (centre + 0.1))[:, None, None]
    onto_contact = minimum_jerk((tau - (centre - 0.1)) / (1.0 - (centre - 0.1)))[:, None, None]
    return rest_tips + to_point * (approach_points - rest_tips) + onto_contact * (targets - approach_points)


def _digit_timing(rest_tips: np.ndarray, targets: np.ndarray, normals: np.ndarray, involved: np.ndarray,
                  amplitude: float, fraction: float) -> tuple[float, float]:
    """Amplitude and ``centre`` of ``digit_paths``: the planned maximum grip aperture falls at
    ``fraction`` of the reach and exceeds the start and final apertures by at least 1 cm (the
    smallest multiple of the nominal ``amplitude`` that does so)."""
    tau = np.linspace(0.0, 1.0, 401)
    centres = np.linspace(0.45, 0.8, 36)
    ends = grip_aperture(np.stack([rest_tips, targets]), involved)
    for factor in (1.0, 1.5, 2.0, 3.0):
        apertures = np.array([grip_aperture(digit_paths(rest_tips, targets, normals, tau, factor * amplitude, c),
                                            involved) for c in centres])
        best = int(np.argmin(np.abs(tau[np.argmax(apertures, axis=1)] - fraction)))
        if apertures[best].max() >= ends.max() + 0.01:
            break
    return factor * amplitude, float(centres[best])


# ---------------------------------------------------------------------------------- sampling
def _resample(motion: HumanGraspMotion, values: np.ndarray, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    if not 1.0 <= rate_hz <= 2000.0:
        raise ValueError(f"rate_hz must be in [1, 2000], got {rate_hz!r}")
    t = np.arange(0.0, motion.t[-1] + 1e-9, 1.0 / rate_hz)
    flat = values.reshape(len(motion.t), -1)
    out = np.stack([np.interp(t, motion.t, flat[:, k]) for k in range(flat.shape[1])], axis=1)
    return t, out.reshape((len(t),) + values.shape[1:])


def sample_mocap(motion: HumanGraspMotion, rate_hz: float = 100.0, noise_m: float = 0.0005,
                 gap_prob: float = 0.002, gap_s: tuple[float, float] = (0.03, 0.25),
                 seed: int = 0) -> MocapSample:
    """Markers as a Vicon system records them: resampled, Gaussian noise (``noise_m`` per axis) and
    occasional gaps (NaN): each marker starts a gap at a frame with probability ``gap_prob``,
    lasting a uniform ``gap_s`` seconds."""
    if noise_m < 0 or not 0.0 <= gap_prob <= 1.0:
        raise ValueError("noise_m must be >= 0 and gap_prob in [0, 1]")
    rng = np.random.default_rng(seed)
    t, markers = _resample(motion, motion.markers, rate_hz)
    markers = markers + rng.normal(0.0, noise_m, markers.shape)
    starts = rng.random(markers.shape[:2]) < gap_prob
    for frame, marker in zip(*np.nonzero(starts)):
        length = int(np.ceil(rng.uniform(*gap_s) * rate_hz))
        markers[frame: frame + length, marker] = np.nan
    return MocapSample(t=t, markers=markers, marker_names=motion.marker_names, rate_hz=rate_hz)


def sample_stereo(motion: HumanGraspMotion, rate_hz: float = 25.0, noise_m: float = 0.004,
                  seed: int = 0) -> StereoSample:
    """Hand position (palm centre) and fingertips as the stereo tracker delivers them: resampled to
    the camera rate with Gaussian noise of ``noise_m`` per axis (several millimetres)."""
    if noise_m < 0:
        raise ValueError("noise_m must be >= 0")
    rng = np.random.default_rng(seed)
    t, hand = _resample(motion, motion.hand_position, rate_hz)
    _, tips = _resample(motion, motion.fingertips_world, rate_hz)
    return StereoSample(t=t, hand_position=hand + rng.normal(0.0, noise_m, hand.shape),
                        fingertips=tips + rng.normal(0.0, noise_m, tips.shape), rate_hz=rate_hz)
