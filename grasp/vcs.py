"""Virtual Contact Strip for volar grasps (thesis §4.3.4, Eq 4.23-4.24).

A finger is a chain of segments s_0 .. s_{B-1} from its root joint j_0 to the fingertip.  Given
the fingertip position that the VSG integrates, the chain is placed in the plane through the
root and the tip whose normal is the root joint's flexion axis, with equal bending at every
joint (the "trapezoid with equal inner angles" of the finger IK in §7.3.2).  Each segment is
sampled at equidistant points x_bm; from each point a ray runs along v_m = z_j0 x (x_{b+1} - x_b)
(Eq 4.23), towards the palmar side of the segment, and meets the object surface at the virtual
contact point x^_cbm.  A zero-length spring pulls x_bm towards x^_cbm; points whose ray misses the
object get no force.  The fingertip receives the sum of the sample forces (Eq 4.24), each sample
spring having stiffness kc_i / M (M samples per finger), so that a finger lying on the object
along its whole length feels the contact stiffness kc_i of the spring the strip replaces.

Objects (``ObjectShape``): sphere, cylinder, disc (a short cylinder) and box, each with a centre
and a rotation in the hand frame; rays are intersected analytically.  Any five-finger hand can be
described by ``HandKinematics`` (per finger: root position, flexion axis, segment lengths).
A sample point already inside the object is pulled to the nearest surface crossing along its
ray line, i.e. out of the object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from grasp.vsg import N_FINGERS

SHAPES = ("sphere", "cylinder", "disc", "box")
_EPS = 1e-12


def _vec(value: np.ndarray, shape: tuple[int, ...], name: str) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected a finite array of shape {shape}, got {np.shape(value)}")
    return arr


@dataclass(frozen=True)
class FingerKinematics:
    """One finger: root joint position (3,), flexion axis z_j0 (3,, positive rotation about it
    curls the finger towards the palm) and segment lengths (B,), metres, hand frame."""

    root: np.ndarray
    flexion_axis: np.ndarray
    segment_lengths: np.ndarray
    max_bend: float = 1.4  # largest equal bend per joint (rad)

    def __post_init__(self) -> None:
        object.__setattr__(self, "root", _vec(self.root, (3,), "root"))
        axis = _vec(self.flexion_axis, (3,), "flexion_axis")
        n = np.linalg.norm(axis)
        if n < 1e-9:
            raise ValueError("flexion_axis must not be zero")
        object.__setattr__(self, "flexion_axis", axis / n)
        lengths = np.array(self.segment_lengths, dtype=float)
        if lengths.ndim != 1 or lengths.size < 1 or not np.all(np.isfinite(lengths)) or np.any(lengths <= 0):
            raise ValueError(f"segment_lengths: expected positive lengths, got {self.segment_lengths!r}")
        object.__setattr__(self, "segment_lengths", lengths)
        if not (0 < self.max_bend < math.pi):
            raise ValueError("max_bend must lie in (0, pi)")
        # chord length of the equally bent chain as a function of the bend, for the inverse
        bends = np.linspace(0.0, self.max_bend, 257)
        chord = np.abs(self._chain(bends)[..., -1])
        object.__setattr__(self, "_bends", bends)
        object.__setattr__(self, "_chords", chord)

    def _chain(self, bend: np.ndarray) -> np.ndarray:
        """Joint positions of the chain bent equally by ``bend`` at every joint, as complex
        numbers in the finger plane with the first segment along +1; shape (..., B+1)."""
        bend = np.asarray(bend, dtype=float)[..., None]
        b = np.arange(self.segment_lengths.size)
        steps = self.segment_lengths * np.exp(1j * bend * b)
        return np.concatenate([np.zeros(bend.shape[:-1] + (1,), complex), np.cumsum(steps, axis=-1)], axis=-1)

    def joint_positions(self, tip: np.ndarray) -> np.ndarray:
        """Positions (B+1, 3) of root, joints and tip for a fingertip position ``tip``.

        The tip is reached exactly when its distance to the root lies in the chain's range;
        otherwise the chain points at it, straight (too far) or fully bent (too close).
        """
        tip = np.asarray(tip, dtype=float)
        chord = tip - self.root
        d = np.linalg.norm(chord)
        u = chord / d if d > _EPS else np.cross(self.flexion_axis, [1.0, 0.0, 0.0])
        n = self.flexion_axis - np.dot(self.flexion_axis, u) * u
        nn = np.linalg.norm(n)
        n = n / nn if nn > _EPS else self.flexion_axis
        e2 = np.cross(n, u)  # rotating u by +90 deg about n: the direction of flexion
        bend = float(np.interp(d, self._chords[::-1], self._bends[::-1]))
        chain = self._chain(bend)
        rotate = np.exp(-1j * np.angle(chain[-1])) if abs(chain[-1]) > _EPS else 1.0
        chain = chain * rotate
        return self.root + chain.real[:, None] * u + chain.imag[:, None] * e2


@dataclass(frozen=True)
class HandKinematics:
    """Five fingers, thumb first (index 0..4 = thumb, index, middle, ring, pinkie)."""

    fingers: tuple[FingerKinematics, ...]

    def __post_init__(self) -> None:
        if len(self.fingers) != N_FINGERS or not all(isinstance(f, FingerKinematics) for f in self.fingers):
            raise ValueError("a hand needs exactly five FingerKinematics, thumb first")

    @classmethod
    def reference_human(cls) -> "HandKinematics":
        """An adult human hand in the hand frame of ``grasp.taxonomy`` (origin at the middle
        finger's MCP joint, x the palm normal, y across from index to pinkie, z along the middle
        finger): MCP joints on the knuckle line, phalanx lengths after common anthropometric
        tables (m)."""
        y_axis = np.array([0.0, 1.0, 0.0])
        thumb_dir = np.array([0.25, -0.45, 0.86])
        thumb_axis = np.cross(thumb_dir, [1.0, 0.0, 0.0])
        return cls((
            FingerKinematics([0.015, -0.040, -0.055], thumb_axis, [0.035, 0.030]),
            FingerKinematics([0.0, -0.019, 0.0], y_axis, [0.045, 0.026, 0.020]),
            FingerKinematics([0.0, 0.0, 0.003], y_axis, [0.050, 0.030, 0.022]),
            FingerKinematics([0.0, 0.019, 0.0], y_axis, [0.047, 0.028, 0.021]),
            FingerKinematics([0.0, 0.037, -0.005], y_axis, [0.037, 0.021, 0.019]),
        ))


@dataclass(frozen=True)
class ObjectShape:
    """An object in the hand frame: ``kind`` in SHAPES, ``centre`` (3,), ``rotation`` (3, 3) whose
    columns are the object axes, and its size in metres: ``radius`` (sphere, cylinder, disc),
    ``half_height`` along the object z axis (cylinder, disc), ``half_extents`` (3,) (box)."""

    kind: str
    centre: np.ndarray
    rotation: np.ndarray = None  # type: ignore[assignment]
    radius: float = 0.0
    half_height: float = 0.0
    half_extents: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.kind not in SHAPES:
            raise ValueError(f"unknown object shape {self.kind!r}; known: {', '.join(SHAPES)}")
        object.__setattr__(self, "centre", _vec(self.centre, (3,), "centre"))
        rot = np.eye(3) if self.rotation is None else _vec(self.rotation, (3, 3), "rotation")
        if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6):
            raise ValueError("rotation must be orthonormal")
        object.__setattr__(self, "rotation", rot)
        if self.kind == "box":
            ext = _vec(self.half_extents, (3,), "half_extents")
            if np.any(ext <= 0):
                raise ValueError("half_extents must be positive")
            object.__setattr__(self, "half_extents", ext)
        else:
            if not (math.isfinite(self.radius) and self.radius > 0):
                raise ValueError("radius must be positive")
            if self.kind in ("cylinder", "disc") and not (math.isfinite(self.half_height) and self.half_height > 0):
                raise ValueError("half_height must be positive")

    def intersect(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First surface crossing of each ray (M, 3) + t (M, 3), t >= 0; for an origin inside
        the object the nearest crossing along the line (either way).  Returns (points (M, 3),
        hit mask (M,))."""
        o = (np.asarray(origins, float) - self.centre) @ self.rotation
        d = np.asarray(directions, float) @ self.rotation
        t_in, t_out = self._slab(o, d)
        hit = t_out >= np.maximum(t_in, 0.0)
        inside = hit & (t_in < 0.0)
        t = np.where(inside, np.where(-t_in < t_out, t_in, t_out), t_in)
        hit &= np.isfinite(t)
        t = np.where(hit, t, 0.0)
        points = self.centre + (o + t[:, None] * d) @ self.rotation.T
        return points, hit

    def _slab(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Entry and exit parameters of the ray lines (object frame); t_in > t_out if missed."""
        if self.kind == "sphere":
            return _quadratic(np.sum(d * d, 1), 2 * np.sum(o * d, 1), np.sum(o * o, 1) - self.radius**2)
        if self.kind == "box":
            return _slabs(o, d, self.half_extents)
        # cylinder / disc: infinite cylinder about z intersected with the slab |z| <= h
        t0, t1 = _quadratic(np.sum(d[:, :2] ** 2, 1), 2 * np.sum(o[:, :2] * d[:, :2], 1),
                            np.sum(o[:, :2] ** 2, 1) - self.radius**2)
        z0, z1 = _slabs(o[:, 2:], d[:, 2:], np.array([self.half_height]))
        return np.maximum(t0, z0), np.minimum(t1, z1)


def _quadratic(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    disc = b * b - 4 * a * c
    ok = (disc >= 0) & (a > _EPS)
    root = np.sqrt(np.where(ok, disc, 0.0))
    a2 = np.where(ok, 2 * a, 1.0)
    # a ray parallel to the cylinder axis: inside for all t if within the radius
    parallel = a <= _EPS
    t0 = np.where(ok, (-b - root) / a2, np.where(parallel & (c <= 0), -np.inf, np.inf))
    t1 = np.where(ok, (-b + root) / a2, np.where(parallel & (c <= 0), np.inf, -np.inf))
    return t0, t1


def _slabs(o: np.ndarray, d: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        ta = (-half - o) * inv
        tb = (half - o) * inv
    lo = np.minimum(ta, tb)
    hi = np.maximum(ta, tb)
    # rays parallel to a slab: inside it for all t, or never
    par = np.abs(d) <= _EPS
    within = np.abs(o) <= half
    lo = np.where(par, np.where(within, -np.inf, np.inf), lo)
    hi = np.where(par, np.where(within, np.inf, -np.inf), hi)
    return lo.max(axis=1), hi.min(axis=1)


@dataclass(frozen=True)
class VirtualContactStrip:
    """The strip of one hand on one object, with ``samples_per_segment`` points per segment."""

    hand: HandKinematics
    shape: ObjectShape
    samples_per_segment: int = 4

    def __post_init__(self) -> None:
        if not isinstance(self.samples_per_segment, int) or self.samples_per_segment < 1:
            raise ValueError("samples_per_segment must be a positive integer")

    def sample_points(self, finger: int, tip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sample points x_bm (M, 3) along the finger's segments and their rays v_m (Eq 4.23)."""
        f = self.hand.fingers[finger]
        joints = f.joint_positions(tip)
        seg = np.diff(joints, axis=0)  # (B, 3): x_{b+1} - x_b
        frac = (np.arange(self.samples_per_segment) + 1.0) / self.samples_per_segment
        points = (joints[:-1, None, :] + frac[None, :, None] * seg[:, None, :]).reshape(-1, 3)
        rays = np.repeat(np.cross(f.flexion_axis, seg), self.samples_per_segment, axis=0)
        return points, rays

    def contact_points(self, finger: int, tip: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(sample points, virtual contact points x^_cbm, hit mask) of one finger."""
        points, rays = self.sample_points(finger, tip)
        hits, mask = self.shape.intersect(points, rays)
        return points, hits, mask

    def forces(self, fingertips: np.ndarray, velocities: np.ndarray, stiffness: np.ndarray) -> np.ndarray:
        """Strip force on each fingertip (Eq 4.24), shape (5, 3).

        ``stiffness`` is kc_i(t) per finger (0: no strip for that finger).  Each hitting sample
        pulls with (kc_i / M) (x^_cbm - x_bm); the fingertip is damped critically for the summed
        stiffness, -2 sqrt(kc_i h / M) v_i with h the number of hitting samples.
        """
        x = _vec(fingertips, (N_FINGERS, 3), "fingertips")
        v = _vec(velocities, (N_FINGERS, 3), "velocities")
        k = _vec(stiffness, (N_FINGERS,), "stiffness")
        out = np.zeros((N_FINGERS, 3))
        for i in range(N_FINGERS):
            if k[i] <= 0:
                continue
            points, hits, mask = self.contact_points(i, x[i])
            m = points.shape[0]
            n_hit = int(mask.sum())
            if n_hit == 0:
                continue
            per_sample = k[i] / m
            out[i] = per_sample * (hits[mask] - points[mask]).sum(axis=0) - 2.0 * math.sqrt(per_sample * n_hit) * v[i]
        return out
