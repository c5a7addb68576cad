"""Regenerate the grasp annotations of ``objects.json`` for the reference objects (s = 1).

The annotations were made the way a grasp planner annotates a known object: for each grasp type
and reference object we choose the pose of the reference hand (``grasp.humanhand``, scale 1) and
each digit's abduction, then close every involved digit along its flexion joints until a phalanx
touches the surface; if that was not the fingertip, the proximal joint is held and the distal
joints close further until the fingertip touches. The fingertip's touching point is the contact.
Uninvolved digits keep a rest posture; their fingertip positions are stored flagged as rest.

Run ``python -m grasp.data.design_annotations`` to rewrite ``grasp/data/objects.json``.
"""

from __future__ import annotations

import argparse
import colorsys
import json
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from grasp.humanhand import HumanHand, N_JOINTS
from grasp.objects import SHAPES, SIZE_SCALES, parse_catalog, signed_distance, surface_normal
from grasp.synth import palm_gap

REFERENCE_DIMENSIONS = {
    "box": {"half_extents": [0.03, 0.03, 0.05]},
    "sphere": {"radius": 0.04},
    "cylinder": {"radius": 0.035, "height": 0.12},
    "disc": {"radius": 0.05, "thickness": 0.025},
}
DENSITY = 600.0  # kg/m³, a light wood
VOLUME = {
    "box": 0.06 * 0.06 * 0.10,
    "sphere": 4.0 / 3.0 * np.pi * 0.04 ** 3,
    "cylinder": np.pi * 0.035 ** 2 * 0.12,
    "disc": np.pi * 0.05 ** 2 * 0.025,
}
HUES = {shape: [65 + 23 * (4 * k + j) for k in range(3)] for j, shape in enumerate(SHAPES)}

class _ReferenceObject:
    """The reference object's surface, as ``palm_gap`` needs it."""

    def __init__(self, shape, dims):
        self.shape, self.dims = shape, dims

    def signed_distance(self, points):
        return signed_distance(self.shape, self.dims, points)


def spherical(radius, azimuth_deg, elevation_deg):
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    return [radius * np.cos(el) * np.cos(az), radius * np.cos(el) * np.sin(az), radius * np.sin(el)]


def on_cylinder(radius, azimuth_deg, z):
    az = np.radians(azimuth_deg)
    return [radius * np.cos(az), radius * np.sin(az), z]


def hand_axes(palm_normal, thumb_dir) -> np.ndarray:
    """Rotation with x = palm normal and y = thumb direction (made orthogonal), z = x × y."""
    x = np.asarray(palm_normal, float)
    x /= np.linalg.norm(x)
    y = np.asarray(thumb_dir, float) - np.dot(thumb_dir, x) * x
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])


def tilt(rot: np.ndarray, axis: str, angle_deg: float) -> np.ndarray:
    """Rotate a hand orientation about one of its own axes."""
    vec = {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}[axis]
    return rot @ Rotation.from_rotvec(np.radians(angle_deg) * np.array(vec, float)).as_matrix()


TOP = hand_axes([0, 0, -1], [0, 1, 0])          # palm down, fingers forward (+x), thumb left (+y)
SIDE = hand_axes([0, 1, 0], [0, 0, 1])          # palm facing +y, thumb up, fingers forward (+x)
R_S, R_C, R_D = 0.04, 0.035, 0.05
N = None

# grasp type -> shape -> (hand rotation, palm-centre position, desired contact per digit or None
# for an uninvolved digit, volar). The demonstrator stands at -x; the forearm points to -x.
DESIGNS = {
    "spherical_power": {"sphere": (tilt(TOP, "y", 20), [-0.012, 0.0, 0.054], [
        spherical(R_S, 150, -5), spherical(R_S, 45, -10), spherical(R_S, 5, -15),
        spherical(R_S, -35, -15), spherical(R_S, -75, -10)], True)},
    "spherical_precision": {"sphere": (tilt(TOP, "y", 15), [-0.025, 0.0, 0.085], [
        spherical(R_S, 160, 20), spherical(R_S, 50, 20), spherical(R_S, 10, 15),
        spherical(R_S, -30, 15), spherical(R_S, -70, 20)], False)},
    "circular_power": {"disc": (TOP, [-0.040, 0.0, 0.03], [
        on_cylinder(R_D, 120, 0.0), on_cylinder(R_D, 45, 0.0), on_cylinder(R_D, 10, 0.0),
        on_cylinder(R_D, -25, 0.0), on_cylinder(R_D, -60, 0.0)], True)},
    "circular_disk": {"disc": (tilt(TOP, "y", 15), [-0.030, 0.0, 0.060], [
        on_cylinder(R_D, 175, 0.0), on_cylinder(R_D, 50, 0.0), on_cylinder(R_D, 15, 0.0),
        on_cylinder(R_D, -20, 0.0), on_cylinder(R_D, -55, 0.0)], False)},
    "heavy_power_wrap": {"cylinder": (tilt(SIDE, "x", -12), [0.002, -0.049, -0.005], [
        on_cylinder(R_C, 165, 0.045), on_cylinder(R_C, 75, 0.035), on_cylinder(R_C, 75, 0.012),
        on_cylinder(R_C, 70, -0.012), on_cylinder(R_C, 60, -0.032)], True)},
    "medium_precision_wrap": {"cylinder": (SIDE, [0.0, -0.049, 0.0], [
        on_cylinder(R_C, -160, 0.045), on_cylinder(R_C, 40, 0.033), on_cylinder(R_C, 40, 0.011),
        on_cylinder(R_C, 35, -0.012), on_cylinder(R_C, 25, -0.031)], True)},
    "adducted_wrap": {"cylinder": (SIDE, [0.0, -0.049, -0.012], [
        on_cylinder(R_C, -120, 0.055), on_cylinder(R_C, 40, 0.021), on_cylinder(R_C, 40, -0.001),
        on_cylinder(R_C, 35, -0.024), on_cylinder(R_C, 25, -0.043)], True)},
    "prismatic_wrap": {"cylinder": (tilt(SIDE, "x", 25), [0.0, -0.049, 0.022], [
        on_cylinder(R_C, 170, 0.04), on_cylinder(R_C, 20, 0.012), on_cylinder(R_C, 20, -0.008),
        on_cylinder(R_C, 15, -0.02), on_cylinder(R_C, 10, -0.038)], True)},
    "thumb_4_finger": {
        "sphere": (tilt(TOP, "y", 35), [-0.028, 0.0, 0.090], [
            spherical(R_S, 175, 25), spherical(R_S, 50, 25), spherical(R_S, 15, 25), spherical(R_S, -20, 25),
            spherical(R_S, -55, 25)], False),
        "box": (tilt(TOP, "y", 35), [-0.012, 0.0, 0.105], [
            [-0.03, 0.0, 0.03], [0.03, 0.024, 0.03], [0.03, 0.008, 0.03], [0.03, -0.008, 0.03],
            [0.03, -0.024, 0.03]], False),
        "cylinder": (tilt(TOP, "y", 35), [-0.014, 0.0, 0.112], [
            on_cylinder(R_C, 180, 0.04), on_cylinder(R_C, 40, 0.04), on_cylinder(R_C, 12, 0.04),
            on_cylinder(R_C, -16, 0.04), on_cylinder(R_C, -44, 0.04)], False),
    },
    "thumb_3_finger": {
        "sphere": (tilt(TOP, "y", 35), [-0.028, 0.0, 0.090], [
            spherical(R_S, 175, 25), spherical(R_S, 45, 25), spherical(R_S, 0, 25), spherical(R_S, -45, 25), N],
            False),
        "box": (tilt(TOP, "y", 35), [-0.012, 0.0, 0.105], [
            [-0.03, 0.0, 0.03], [0.03, 0.02, 0.03], [0.03, 0.0, 0.03], [0.03, -0.02, 0.03], N], False),
        "cylinder": (tilt(TOP, "y", 35), [-0.014, 0.0, 0.112], [
            on_cylinder(R_C, 180, 0.04), on_cylinder(R_C, 35, 0.04), on_cylinder(R_C, 0, 0.04),
            on_cylinder(R_C, -35, 0.04), N], False),
    },
    "tripod": {
        "cylinder": (tilt(TOP, "y", 40), [-0.030, 0.0, 0.125], [
            on_cylinder(R_C, 180, 0.05), on_cylinder(R_C, 60, 0.05), on_cylinder(R_C, -60, 0.05), N, N], False),
        "sphere": (tilt(TOP, "y", 35), [-0.030, 0.0, 0.090], [
            spherical(R_S, 170, 25), spherical(R_S, 50, 25), spherical(R_S, -40, 25), N, N], False),
        "box": (tilt(TOP, "y", 40), [-0.030, 0.0, 0.120], [
            [-0.03, 0.01, 0.03], [0.03, 0.012, 0.03], [0.01, -0.03, 0.03], N, N], False),
    },
    "pinch": {
        "box": (tilt(TOP, "y", 45), [-0.025, 0.0, 0.125], [
            [-0.03, 0.0, 0.035], [0.03, 0.0, 0.035], N, N, N], False),
        "cylinder": (tilt(TOP, "y", 45), [-0.030, 0.0, 0.130], [
            on_cylinder(R_C, 180, 0.045), on_cylinder(R_C, 0, 0.045), N, N, N], False),
    },
}


def digit_points(hand: HumanHand, q: np.ndarray, digit: int, n: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """Points along a digit's capsules (hand frame, (..., P, 3)) with radii (P,); last = fingertip."""
    kin = hand.forward(q)
    d = hand.digits[digit]
    ends = [kin.joint_positions[..., digit, s, :] for s in range(3)] + [kin.fingertips[..., digit, :]]
    pts, radii = [], []
    for s in range(3):
        for a in np.linspace(0.0, 1.0, n, endpoint=s == 2):
            pts.append(ends[s] + a * (ends[s + 1] - ends[s]))
            radii.append(d.segment_radii[s] if s < 2 or a < 1 else d.tip_radius)
    return np.stack(pts, axis=-2), np.array(radii)


def table_height(shape, dims) -> float:
    """Table top in the object frame (the object rests on it)."""
    if shape == "box":
        return -float(dims["half_extents"][2])
    if shape == "sphere":
        return -float(dims["radius"])
    return -0.5 * float(dims["height" if shape == "cylinder" else "thickness"])


def _gaps(hand, qs, digit, shape, dims, pose):
    """Clearance of the digit from the object and the table (min over the digit, fingertip's own)."""
    pts, radii = digit_points(hand, qs, digit)
    world = pts @ pose[:3, :3].T + pose[:3, 3]
    gap = signed_distance(shape, dims, world) - radii
    table_gap = world[..., 2] - table_height(shape, dims) - radii - 0.002
    return np.minimum(gap, table_gap), gap[..., -1]


def close_digit(hand, q, digit, shape, dims, pose, flex_share):
    """Close one digit from ``q`` until its fingertip touches; ``flex_share`` weights the proximal
    joint's share of the closing. Returns the touching joint vector or None."""
    k = 4 * digit
    hi = hand.joint_limits[k + 1: k + 3, 1]
    start = q[k + 1: k + 3]
    end = np.array([start[0] + flex_share * (hi[0] - start[0]), hi[1]])
    c = np.linspace(0.0, 1.0, 600)[:, None]
    qs = np.repeat(q[None], len(c), axis=0)
    qs[:, k + 1: k + 3] = start + c * (end - start)
    qs = hand.couple(qs)
    points_gap, tip_gap = _gaps(hand, qs, digit, shape, dims, pose)
    if tip_gap[0] <= 0.0:
        return None
    # a phalanx base that already rests on the object (the palm is there) may stay as deep as it was
    baseline = np.minimum(points_gap[0], 0.0)
    gap = (points_gap - baseline).min(axis=-1)
    touching = np.flatnonzero(gap[1:] <= 0.0) + 1
    if touching.size == 0:
        return None
    first = qs[touching[0]]
    if tip_gap[touching[0]] <= 5e-4:
        return first
    qs2 = np.repeat(first[None], len(c), axis=0)
    qs2[:, k + 1] = first[k + 1] - 0.3 * c[:, 0]
    qs2[:, k + 2] = first[k + 2] + c[:, 0] * (hi[1] - first[k + 2])
    qs2 = hand.clip(qs2)
    points_gap, tip_gap = _gaps(hand, qs2, digit, shape, dims, pose)
    ok = np.flatnonzero(tip_gap <= 0.0)
    if ok.size == 0:
        return None
    gap = (points_gap[ok[0]] - np.minimum(points_gap[0], 0.0)).min()
    return qs2[ok[0]] if gap > -1.5e-3 else None


def contact_of(hand, q, digit, shape, dims, pose):
    tip = pose[:3, :3] @ hand.fingertips(q)[digit] + pose[:3, 3]
    return tip - signed_distance(shape, dims, tip) * surface_normal(shape, dims, tip)


def design(grasp_type, shape):
    """Best annotation over small sideways shifts of the hand (non-volar grasps only)."""
    volar = DESIGNS[grasp_type][shape][3]
    shifts = [0.0] if volar else [-0.02, -0.01, 0.0, 0.01]
    results = []
    for shift in shifts:
        try:
            results.append(design_at(grasp_type, shape, np.array([0.0, shift, 0.0])))
        except RuntimeError as error:
            last_error = error
    if not results:
        raise last_error
    return min(results, key=lambda r: r[2])[:2]


def design_at(grasp_type, shape, shift):
    rot, position, targets, volar = DESIGNS[grasp_type][shape]
    position = np.asarray(position, float) + shift
    dims = {k: np.asarray(v, float) if isinstance(v, list) else v for k, v in REFERENCE_DIMENSIONS[shape].items()}
    involved = [t is not None for t in targets]
    hand = HumanHand(1.0)
    pose = np.eye(4)
    pose[:3, :3] = rot
    pose[:3, 3] = position
    reference = _ReferenceObject(shape, dims)
    if volar:
        for _ in range(8):
            pose[:3, 3] += palm_gap(hand, reference, pose) * rot[:, 0]
        position = pose[:3, 3].copy()
    rest = hand.rest_posture()
    q = rest.copy()
    q[[1, 2]] = (-0.2, 0.0)  # the thumb opens before it closes
    for i in range(1, 5):
        q[4 * i + 1: 4 * i + 3] = (-0.35, 0.0)
    contacts = [None] * 5
    placed_tips: list[tuple[np.ndarray, float]] = []
    total_cost = 0.0
    for digit in (1, 2, 3, 4, 0):
        k = 4 * digit
        if not involved[digit]:
            for posture in ([0.0, 1.35, 1.5, 1.0], [0.0, 0.5, 0.6, 0.4], [0.0, -0.2, 0.2, 0.13]):
                q[k: k + 4] = posture
                q = hand.clip(q)
                gap, _ = _gaps(hand, q, digit, shape, dims, pose)
                if gap.min() > 0.004:
                    break
            else:
                raise RuntimeError(f"{grasp_type}/{shape}: resting digit {digit} touches the object")
            contacts[digit] = pose[:3, :3] @ hand.fingertips(q)[digit] + pose[:3, 3]
            continue
        best = None
        lo, hi = hand.joint_limits[k]
        for abd in np.linspace(lo, hi, 17):
            for share in (0.0, 0.15, 0.35, 0.6, 0.85, 1.0):
                trial = q.copy()
                trial[k] = abd
                closed = close_digit(hand, trial, digit, shape, dims, pose, share)
                if closed is None:
                    continue
                tip = pose[:3, :3] @ hand.fingertips(closed)[digit] + pose[:3, 3]
                clash = sum(max(0.0, r + hand.digits[digit].tip_radius + 0.002 - np.linalg.norm(tip - p))
                            for p, r in placed_tips)
                cost = np.linalg.norm(contact_of(hand, closed, digit, shape, dims, pose) - targets[digit]) + 10 * clash
                if best is None or cost < best[0]:
                    best = (cost, closed)
        if best is None:
            raise RuntimeError(f"{grasp_type}/{shape}: digit {digit} cannot touch the object")
        q = best[1]
        total_cost += best[0]
        contacts[digit] = contact_of(hand, q, digit, shape, dims, pose)
        placed_tips.append((pose[:3, :3] @ hand.fingertips(q)[digit] + pose[:3, 3], hand.digits[digit].tip_radius))
    gap = palm_gap(hand, reference, pose)
    if volar and abs(gap) > 0.0005:
        raise RuntimeError(f"{grasp_type}/{shape}: volar grasp but palm is {gap*1000:.1f} mm off")
    if not volar and gap < 0.005:
        raise RuntimeError(f"{grasp_type}/{shape}: non-volar grasp but palm touches ({gap*1000:.1f} mm)")
    quat = Rotation.from_matrix(rot).as_quat()
    return {
        "hand_pose": {"position": [round(float(v), 6) for v in position],
                      "quat_wxyz": [round(float(v), 8) for v in np.roll(quat, 1)]},
        "contacts": [[round(float(v), 6) for v in c] for c in contacts],
        "involved": involved,
        "volar": bool(volar),
    }, q, total_cost


def build() -> dict:
    shapes = {}
    for shape in SHAPES:
        grasps = {t: design(t, shape)[0] for t in DESIGNS if shape in DESIGNS[t]}
        shapes[shape] = {
            "dimensions": REFERENCE_DIMENSIONS[shape],
            "mass": round(DENSITY * VOLUME[shape], 4),
            "rgb": {size: [round(c, 3) for c in colorsys.hsv_to_rgb(h / 360.0, 0.9, 0.85)]
                    for size, h in zip(SIZE_SCALES, HUES[shape])},
            "grasps": grasps,
        }
    return {"version": 1, "table_rgb": [0.78, 0.78, 0.78], "shapes": shapes}


def main() -> None:
    parser = argparse.ArgumentParser(description="Regenerate the grasp annotations of objects.json.")
    parser.add_argument("--only", nargs="*", help="redesign only these grasp types, keep the others")
    args = parser.parse_args()
    if args.only:
        data = json.loads(Path(__file__).with_name("objects.json").read_text(encoding="utf-8"))
        for shape in SHAPES:
            for t in args.only:
                if shape in DESIGNS[t]:
                    data["shapes"][shape]["grasps"][t] = design(t, shape)[0]
    else:
        data = build()
    parse_catalog(data)
    path = Path(__file__).with_name("objects.json")
    path.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
