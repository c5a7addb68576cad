"""Adapting a stored grasp primitive to a perceived object, and judging the grasp (thesis §7.5, §8.5).

Pure functions the executor composes (no robot, no I/O):

* :func:`object_scale` — the object scale s from the perceived extent against the reference
  object of the same shape (§8.5: "the object scale is determined ...").
* :func:`grasp_yaws` / :func:`object_pose_from_track` — the object pose the robot can infer from
  a perceived centre: upright on the table, yaw free for round shapes, axis-aligned boxes (whose
  symmetry leaves 0 and π, or every quarter turn for a square footprint).
* :func:`adapt_primitive_vsg` — the VSG instance for the perceived object: the annotated contacts
  of the reference object (object knowledge, §7.5) in the primitive's hand frame, then Eq 7.9 with
  the contact stiffness scaled by s_c = u s (u = 2, §8.4.2), the hand moved as the annotation moves
  it for scale s, and the stabilisation springs scaled to the robot hand (r_R, §8.5.2).
* :func:`judge_grasp` — success from the robot's own senses: tactile contact on the involved
  digits and the object's weight on the wrist F/T sensor while holding.

Frames: poses are 4×4 homogeneous transforms, positions in metres; the hand frame is that of
``grasp.humanhand`` (the primitive's and the annotations' convention).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from grasp.adapt import CONTACT_SCALE_FACTOR, adapt_contacts, adapt_to_hand_size, adapt_to_scale
from grasp.integrate import integrate_grasp
from grasp.objects import GraspAnnotation, ObjectModel, _scaled_grasp
from grasp.vsg import VSGParameters

GRAVITY_M_S2 = 9.81


def object_scale(perceived_size: np.ndarray, reference: ObjectModel) -> float:
    """Scale s of a perceived object against the reference (s = 1) object of its shape.

    ``perceived_size`` is the extent (3,) the cameras measured along the base axes (m); s is
    the median ratio of sorted extents to the reference object's sorted bounding extents, which
    is robust to one badly measured axis and to the unknown yaw of a box.
    """
    size = np.asarray(perceived_size, dtype=float)
    if size.shape != (3,) or not np.isfinite(size).all() or np.any(size <= 0):
        raise ValueError(f"perceived size must be three positive extents (m), got {perceived_size!r}")
    ratios = np.sort(size) / np.sort(2.0 * reference.bounding_half_extents)
    return float(np.median(ratios))


def grasp_yaws(shape: str, half_extents: np.ndarray, count: int = 16) -> np.ndarray:
    """Object yaws (rad) equivalent under the shape's symmetry about its vertical axis.

    Round shapes (sphere, cylinder, disc) look the same at every yaw, so ``count`` evenly spaced
    yaws are returned; a box seen axis-aligned is the same at 0 and π, and at every quarter turn
    when its footprint is square.
    """
    if shape in ("sphere", "cylinder", "disc"):
        return np.arange(count) * (2 * np.pi / count)
    if shape == "box":
        hx, hy = np.asarray(half_extents, float)[:2]
        return np.arange(4) * (np.pi / 2) if abs(hx - hy) < 1e-3 else np.array([0.0, np.pi])
    raise ValueError(f"unknown shape {shape!r}")


def object_pose_from_track(centre: np.ndarray, yaw: float) -> np.ndarray:
    """The pose (4×4, base frame) of an upright object with its centre at ``centre`` and ``yaw``."""
    c, s = np.cos(yaw), np.sin(yaw)
    pose = np.eye(4)
    pose[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    pose[:3, 3] = np.asarray(centre, dtype=float)
    return pose


def scaled_annotation(reference: ObjectModel, grasp_type: str, scale: float) -> GraspAnnotation:
    """The annotated grasp of ``grasp_type`` on the reference object moved to scale s (Eq 7.9)."""
    if grasp_type not in reference.grasps:
        raise ValueError(f"{grasp_type!r} is not annotated for {reference.shape} objects; "
                         f"annotated: {list(reference.grasp_types)}")
    return _scaled_grasp(reference.grasps[grasp_type], reference.shape, reference.dimensions, scale)


@dataclass(frozen=True)
class AdaptedGrasp:
    """A primitive adapted to one perceived object: the DMP goal and the VSG instance."""

    hand_pose: np.ndarray
    """Goal of the hand approach: the hand frame (grasp.humanhand convention) in the base frame."""
    vsg: VSGParameters
    scale: float
    object_pose: np.ndarray
    """The object pose the robot assumed (base frame)."""


def adapt_primitive_vsg(
    vsg: VSGParameters, reference: ObjectModel, grasp_type: str, scale: float, hand_length_ratio: float,
    contact_scale_factor: float = CONTACT_SCALE_FACTOR,
) -> VSGParameters:
    """The primitive's VSG adapted to an object of scale s and to a hand of ratio r (§7.5, §8.5.2).

    1. contacts ← the annotated contacts of the reference object in the hand frame (object
       knowledge replaces the demonstrated object's contacts; finger-spring and stabilisation
       lengths follow, Eq 4.18), object centre ← the reference object's centre;
    2. Eq 7.9 about that centre with s, contact stiffness × u s (``grasp.adapt.adapt_to_scale``);
    3. the hand frame moves as the annotation moves it for scale s (the palm keeps its distance
       from the surface), so every point shifts by the opposite of the hand's move;
    4. stabilisation lengths and limits × r_R (``grasp.adapt.adapt_to_hand_size``).
    """
    annotation = reference.grasps[grasp_type]
    moved = scaled_annotation(reference, grasp_type, scale)
    world_to_hand = np.linalg.inv(annotation.hand_pose)
    centre = world_to_hand[:3, 3]
    on_reference = adapt_contacts(vsg, annotation.rest_positions_hand).replace(object_centre=centre)
    scaled = adapt_to_scale(on_reference, scale, centre, contact_scale_factor=contact_scale_factor)
    shift = world_to_hand[:3, :3] @ (moved.hand_pose[:3, 3] - annotation.hand_pose[:3, 3])
    contacts = scaled.contacts - shift
    shifted = adapt_contacts(scaled.replace(contacts=contacts, object_centre=scaled.object_centre - shift), contacts)
    return adapt_to_hand_size(shifted, hand_length_ratio)


@dataclass(frozen=True)
class GraspJudgement:
    success: bool
    reason: str
    touching: tuple[str, ...]
    load_n: float


def judge_grasp(
    touch_forces: dict[str, float], involved: np.ndarray, volar: bool, wrist_force_before_n: np.ndarray,
    wrist_force_holding_n: np.ndarray, object_mass_kg: float, touch_threshold_n: float = 0.2,
    load_fraction: float = 0.4,
) -> GraspJudgement:
    """Was the object lifted and held? From tactile and wrist F/T only (the robot's senses).

    ``touch_forces`` by digit name (thumb … pinkie, and palm), N. Success needs the thumb and at
    least one other involved digit (or the palm, for a volar grasp) touching, and the wrist to
    carry the object: the F/T force, turned into the base frame by the hand's kinematic
    orientation (``wrist_force_before_n`` with the hand at rest and free of contact before the grasp,
    ``wrist_force_holding_n`` in the hold, N; the sensor reports the support of the hand, +m·g
    upwards), must have risen vertically by at least ``load_fraction`` of the object's weight
    (the object's mass is prior knowledge, §8.5). Only the vertical rise counts: the hand's own
    weight (about 8 N on ARMAR-IIIb) seen from a slightly turned wrist changes the sensor-frame
    force by more than a small object weighs. The reference must be free of contact and of
    acceleration: a hand pressing on the object when the close starts (measured over the service
    stack: 1–6 N of its 7.8 N weight carried by a large sphere) made a missed lift feel like a load.
    """
    digits = ("thumb", "index", "middle", "ring", "pinkie")
    touching = tuple(d for d in (*digits, "palm") if touch_forces.get(d, 0.0) >= touch_threshold_n)
    load = float(np.asarray(wrist_force_holding_n, float)[2] - np.asarray(wrist_force_before_n, float)[2])
    opposing = [d for i, d in enumerate(digits[1:], start=1) if involved[i] and d in touching]
    if volar and "palm" in touching:
        opposing.append("palm")
    if "thumb" not in touching and not (volar and "palm" in touching and len(opposing) >= 2):
        return GraspJudgement(False, "no thumb contact while holding", touching, load)
    if not opposing:
        return GraspJudgement(False, "no finger opposes the thumb while holding", touching, load)
    needed = load_fraction * object_mass_kg * GRAVITY_M_S2
    if load < needed:
        return GraspJudgement(False, f"the wrist does not feel the object (load {load:.2f} N < {needed:.2f} N)",
                              touching, load)
    return GraspJudgement(True, "", touching, load)


def warm_up() -> float:
    """Integrate one reference tripod grasp (``grasp.integrate``, compiled with numba) and return
    the wall time it took (s): about 10 s on a fresh install (the compiler), a fraction of a
    second from numba's cache. The executor calls it at start so its first grasp's control loop
    does not stall."""
    t0 = time.perf_counter()
    vsg = reference_vsg("tripod")
    integrate_grasp(vsg, vsg.contacts + 0.02, duration=0.5)
    return time.perf_counter() - t0


def reference_vsg(type_id: str) -> VSGParameters:
    """The Table 8.2 reference set of ``type_id`` (``grasp.taxonomy``) in the hand frame of
    ``grasp.humanhand``.

    The taxonomy's reference geometry uses a knuckle-line frame (origin at the middle finger's
    MCP joint, y from the index to the pinkie side); the hand frame of the primitives has its
    origin at the palm centre, ``PALM_HALF_LENGTH`` proximal of the knuckle line, and y radial.
    So p_H = (x, −y, z + PALM_HALF_LENGTH); spring lengths are unchanged.
    """
    from grasp.humanhand import PALM_HALF_LENGTH
    from grasp.taxonomy import reference_parameters

    vsg = reference_parameters(type_id)
    flip = np.array([1.0, -1.0, 1.0])
    shift = np.array([0.0, 0.0, PALM_HALF_LENGTH])
    return vsg.replace(contacts=vsg.contacts * flip + shift, object_centre=vsg.object_centre * flip + shift)


def reference_primitive_payload(type_id: str, hand_model: str = "reference-human-hand") -> dict:
    """A library version payload (the learner's format) for a Table 8.2 reference set: the VSG
    of :func:`reference_vsg` and hand approach DMPs without forcing term (a plain point attractor
    to the grasp pose, which the executor sets)."""
    from grasp.dmp import DEFAULT_ALPHA, DEFAULT_STIFFNESS
    from grasp.taxonomy import grasp_type

    vsg = reference_vsg(type_id)
    g = grasp_type(type_id)

    def attractor(start: list[float], goal: list[float]) -> dict:
        return {"weights": [[0.0]] * 3, "centres": [1.0], "widths": [1.0], "start": start, "goal": goal,
                "duration": 1.0, "alpha": DEFAULT_ALPHA, "stiffness": DEFAULT_STIFFNESS,
                "damping": 2.0 * float(np.sqrt(DEFAULT_STIFFNESS))}

    return {"grasp_type": type_id, "fingers": [i for i in range(5) if g.fingers_involved[i]], "volar": g.volar,
            "hand_model": hand_model, "vsg": vsg.to_dict(),
            "dmp": {"position": attractor([0.0] * 3, [0.0] * 3),
                    "orientation": attractor([1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])}}
