"""The object catalog: the robot's prior knowledge of its objects (thesis §8.1.2, §8.5).

Four shapes (box, sphere, cylinder, disc), each at the scales s ∈ {0.75, 1.0, 1.25} of a reference
object (s = 1, the "medium" object). Every object has one saturated colour, a mass, and, per grasp
type that applies to it, an annotated grasp: the pose of the hand frame (see ``grasp.humanhand``)
relative to the object at grasp time, the five fingertip contact points in the object frame (for
digits the grasp does not use, their fingertip rest position instead, flagged by ``involved``), and
whether the palm touches the object (``volar``).

Annotations are stored for the reference object in ``grasp/data/objects.json``; other sizes are
computed by the thesis's rule Eq 7.9, v_c' = v_m + s (v_c − v_m) with v_m the object centre, which
for our uniformly scaled shapes puts every contact on the scaled surface. The hand keeps its
orientation and its offset from the surface point nearest to the palm centre, which itself moves by
Eq 7.9, so a palm that touches the reference object touches every size.

Object frame: origin at the object's centre, z up when the object rests on the table (cylinder and
disc axes along z, a box's half extents along x, y, z). The table is assumed light grey
(``TABLE_RGB``); object colours are chosen to be separable from it, from skin and from the robot's red
wrist marker.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

GRASP_TYPES: tuple[str, ...] = (
    "spherical_power", "circular_power", "heavy_power_wrap", "medium_precision_wrap",
    "adducted_wrap", "prismatic_wrap", "spherical_precision", "circular_disk",
    "thumb_4_finger", "thumb_3_finger", "tripod", "pinch",
)
SHAPES: tuple[str, ...] = ("box", "sphere", "cylinder", "disc")
SIZE_SCALES: dict[str, float] = {"small": 0.75, "medium": 1.0, "large": 1.25}
SHAPE_DIMENSIONS: dict[str, tuple[str, ...]] = {
    "box": ("half_extents",),
    "sphere": ("radius",),
    "cylinder": ("radius", "height"),
    "disc": ("radius", "thickness"),
}
TABLE_RGB: tuple[float, float, float] = (0.78, 0.78, 0.78)
"""Assumed table colour (light grey)."""
WRIST_MARKER_RGB: tuple[float, float, float] = (0.9, 0.05, 0.05)
"""The robot's red wrist marker, which object colours must stay clear of."""

CONTACT_SURFACE_TOLERANCE = 1e-3
"""An involved contact point must lie within this distance of the object surface (metres)."""

_CATALOG_RESOURCE = ("grasp.data", "objects.json")


# ---------------------------------------------------------------------------------- surfaces
def signed_distance(shape: str, dimensions: dict[str, Any], points: np.ndarray) -> np.ndarray:
    """Signed distance (metres, negative inside) from ``points`` (..., 3), object frame."""
    p = np.asarray(points, float)
    if shape == "sphere":
        return np.linalg.norm(p, axis=-1) - dimensions["radius"]
    if shape == "box":
        q = np.abs(p) - np.asarray(dimensions["half_extents"], float)
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
        return outside + np.minimum(np.max(q, axis=-1), 0.0)
    if shape in ("cylinder", "disc"):
        half_height = 0.5 * dimensions["height" if shape == "cylinder" else "thickness"]
        q = np.stack([np.linalg.norm(p[..., :2], axis=-1) - dimensions["radius"],
                      np.abs(p[..., 2]) - half_height], axis=-1)
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
        return outside + np.minimum(np.max(q, axis=-1), 0.0)
    raise ValueError(f"unknown shape {shape!r}; expected one of {SHAPES}")


def surface_normal(shape: str, dimensions: dict[str, Any], points: np.ndarray,
                   step: float = 1e-6) -> np.ndarray:
    """Outward unit normal (..., 3): the normalised gradient of the signed distance (central differences)."""
    p = np.asarray(points, float)
    grad = np.zeros(p.shape)
    for k in range(3):
        e = np.zeros(3)
        e[k] = step
        grad[..., k] = signed_distance(shape, dimensions, p + e) - signed_distance(shape, dimensions, p - e)
    norm = np.linalg.norm(grad, axis=-1, keepdims=True)
    return grad / np.where(norm > 0.0, norm, 1.0)


def closest_surface_point(shape: str, dimensions: dict[str, Any], points: np.ndarray) -> np.ndarray:
    """Projection of ``points`` (..., 3) onto the surface along the distance gradient."""
    p = np.asarray(points, float)
    for _ in range(3):
        p = p - signed_distance(shape, dimensions, p)[..., None] * surface_normal(shape, dimensions, p)
    return p


def ray_intersection(shape: str, dimensions: dict[str, Any], origins: np.ndarray,
                     directions: np.ndarray, max_distance: float = 10.0) -> np.ndarray:
    """Distance (...,) along each ray to the first surface hit; ``inf`` if it misses, 0 if it starts inside.

    Sphere tracing on the signed distance (exact for these convex shapes).
    """
    origins = np.asarray(origins, float)
    d = np.asarray(directions, float)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    t = np.zeros(np.broadcast_shapes(origins.shape, d.shape)[:-1])
    active = np.ones(t.shape, bool)
    for _ in range(256):
        dist = signed_distance(shape, dimensions, origins + t[..., None] * d)
        hit = dist < 1e-9
        active &= ~hit & (t < max_distance)
        if not active.any():
            break
        t = np.where(active, t + np.maximum(dist, 0.0), t)
    dist = signed_distance(shape, dimensions, origins + t[..., None] * d)
    return np.where(dist < 1e-6, t, np.inf)


def _scale_dimensions(dimensions: dict[str, Any], s: float) -> dict[str, Any]:
    return {k: (np.asarray(v, float) * s if np.ndim(v) else float(v) * s) for k, v in dimensions.items()}


def pose_matrix(position: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    """4×4 homogeneous transform from a position and a (w, x, y, z) quaternion."""
    t = np.eye(4)
    w, x, y, z = quat_wxyz
    t[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix()
    t[:3, 3] = position
    return t


# ---------------------------------------------------------------------------------- models
@dataclass(frozen=True)
class GraspAnnotation:
    """An annotated grasp of one grasp type on one object (object frame, metres).

    ``hand_pose``: pose of the hand frame at grasp time (4×4). ``contacts`` (5, 3): per digit in
    fingertip order the contact point on the surface when ``involved[i]``, else the digit's fingertip
    rest position. ``volar``: the palm touches the object.
    """

    grasp_type: str
    hand_pose: np.ndarray
    contacts: np.ndarray
    involved: np.ndarray
    volar: bool

    @property
    def rest_positions_hand(self) -> np.ndarray:
        """Contacts and rest positions expressed in the hand frame (5, 3)."""
        inv = np.linalg.inv(self.hand_pose)
        return self.contacts @ inv[:3, :3].T + inv[:3, 3]


@dataclass(frozen=True)
class ObjectModel:
    """One catalog object: shape, size, appearance, mass and annotated grasps."""

    object_id: str
    shape: str
    size: str
    scale: float
    dimensions: dict[str, Any]
    rgb: tuple[float, float, float]
    mass: float
    grasps: dict[str, GraspAnnotation] = field(repr=False)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        return signed_distance(self.shape, self.dimensions, points)

    def surface_normal(self, points: np.ndarray) -> np.ndarray:
        return surface_normal(self.shape, self.dimensions, points)

    def closest_surface_point(self, points: np.ndarray) -> np.ndarray:
        return closest_surface_point(self.shape, self.dimensions, points)

    def ray_intersection(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        return ray_intersection(self.shape, self.dimensions, origins, directions)

    @property
    def bounding_half_extents(self) -> np.ndarray:
        """Half extents (3,) of the axis-aligned bounding box in the object frame."""
        d = self.dimensions
        if self.shape == "box":
            return np.asarray(d["half_extents"], float)
        if self.shape == "sphere":
            return np.full(3, d["radius"])
        half_height = 0.5 * d["height" if self.shape == "cylinder" else "thickness"]
        return np.array([d["radius"], d["radius"], half_height])

    @property
    def rest_height(self) -> float:
        """Height of the object centre above the table when it rests upright (metres)."""
        return float(self.bounding_half_extents[2])

    @property
    def grasp_types(self) -> tuple[str, ...]:
        return tuple(t for t in GRASP_TYPES if t in self.grasps)


# ---------------------------------------------------------------------------------- loading
def _fail(where: str, message: str) -> None:
    raise ValueError(f"object catalog: {where}: {message}")


def _vector(value: Any, n: int, where: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        _fail(where, f"expected {n} numbers, got {value!r}")
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        _fail(where, f"expected {n} finite numbers, got {value!r}")
    return arr


def _positive(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
        _fail(where, f"expected a positive number, got {value!r}")
    return float(value)


def _parse_dimensions(shape: str, raw: Any, where: str) -> dict[str, Any]:
    if not isinstance(raw, dict) or set(raw) != set(SHAPE_DIMENSIONS[shape]):
        _fail(where, f"a {shape} needs exactly the dimensions {SHAPE_DIMENSIONS[shape]}, got {raw!r}")
    if shape == "box":
        half = _vector(raw["half_extents"], 3, f"{where}.half_extents")
        if np.any(half <= 0):
            _fail(where, f"half extents must be positive, got {raw['half_extents']!r}")
        return {"half_extents": half}
    return {k: _positive(v, f"{where}.{k}") for k, v in raw.items()}


def _parse_grasp(grasp_type: str, raw: Any, shape: str, dims: dict[str, Any], where: str) -> GraspAnnotation:
    if grasp_type not in GRASP_TYPES:
        _fail(where, f"unknown grasp type {grasp_type!r}; expected one of {GRASP_TYPES}")
    if not isinstance(raw, dict):
        _fail(where, "expected an object with hand_pose, contacts, involved, volar")
    missing = {"hand_pose", "contacts", "involved", "volar"} - set(raw)
    if missing:
        _fail(where, f"missing keys {sorted(missing)}")
    pose = raw["hand_pose"]
    if not isinstance(pose, dict) or set(pose) != {"position", "quat_wxyz"}:
        _fail(f"{where}.hand_pose", "expected {position: [x,y,z], quat_wxyz: [w,x,y,z]}")
    position = _vector(pose["position"], 3, f"{where}.hand_pose.position")
    quat = _vector(pose["quat_wxyz"], 4, f"{where}.hand_pose.quat_wxyz")
    if abs(np.linalg.norm(quat) - 1.0) > 1e-4:
        _fail(f"{where}.hand_pose.quat_wxyz", f"quaternion is not unit length (norm {np.linalg.norm(quat):.6f})")
    contacts = raw["contacts"]
    if not isinstance(contacts, list) or len(contacts) != 5:
        _fail(f"{where}.contacts", "expected five points (thumb, index, middle, ring, pinkie)")
    contacts = np.array([_vector(c, 3, f"{where}.contacts[{i}]") for i, c in enumerate(contacts)])
    involved = raw["involved"]
    if not isinstance(involved, list) or len(involved) != 5 or not all(isinstance(b, bool) for b in involved):
        _fail(f"{where}.involved", f"expected five booleans, got {involved!r}")
    involved = np.array(involved, bool)
    if not involved[0] or involved.sum() < 2:
        _fail(f"{where}.involved", "a grasp of the catalog needs the thumb and at least one finger")
    if not isinstance(raw["volar"], bool):
        _fail(f"{where}.volar", f"expected a boolean, got {raw['volar']!r}")
    off_surface = np.abs(signed_distance(shape, dims, contacts[involved]))
    if np.any(off_surface > CONTACT_SURFACE_TOLERANCE):
        _fail(f"{where}.contacts", f"involved contacts lie {off_surface.max() * 1000:.1f} mm off the surface")
    return GraspAnnotation(grasp_type, pose_matrix(position, quat / np.linalg.norm(quat)), contacts,
                           involved, raw["volar"])


def _scaled_grasp(g: GraspAnnotation, shape: str, reference_dims: dict[str, Any], s: float) -> GraspAnnotation:
    """The annotation for the object at scale ``s`` (Eq 7.9 with the object centre as v_m)."""
    contacts = g.contacts.copy()
    contacts[g.involved] *= s
    origin = g.hand_pose[:3, 3]
    nearest = closest_surface_point(shape, reference_dims, origin)
    pose = g.hand_pose.copy()
    pose[:3, 3] = s * nearest + (origin - nearest)
    moved = pose @ np.linalg.inv(g.hand_pose)
    rest = ~g.involved
    contacts[rest] = g.contacts[rest] @ moved[:3, :3].T + moved[:3, 3]
    return GraspAnnotation(g.grasp_type, pose, contacts, g.involved.copy(), g.volar)


def _parse_colour(value: Any, where: str) -> tuple[float, float, float]:
    rgb = _vector(value, 3, where)
    if np.any(rgb < 0) or np.any(rgb > 1):
        _fail(where, f"colour components must be in [0, 1], got {value!r}")
    return tuple(float(c) for c in rgb)


def parse_catalog(data: Any) -> dict[str, ObjectModel]:
    """Validate catalog data (the parsed JSON) and build every object model; ValueError on bad data."""
    if not isinstance(data, dict) or data.get("version") != 1 or not isinstance(data.get("shapes"), dict):
        _fail("top level", "expected {version: 1, shapes: {...}}")
    unknown = set(data["shapes"]) - set(SHAPES)
    if unknown:
        _fail("shapes", f"unknown shapes {sorted(unknown)}; expected {SHAPES}")
    models: dict[str, ObjectModel] = {}
    for shape in SHAPES:
        raw = data["shapes"].get(shape)
        if not isinstance(raw, dict):
            _fail(f"shapes.{shape}", "missing")
        missing = {"dimensions", "mass", "rgb", "grasps"} - set(raw)
        if missing:
            _fail(f"shapes.{shape}", f"missing keys {sorted(missing)}")
        dims = _parse_dimensions(shape, raw["dimensions"], f"shapes.{shape}.dimensions")
        mass = _positive(raw["mass"], f"shapes.{shape}.mass")
        colours = raw["rgb"]
        if not isinstance(colours, dict) or set(colours) != set(SIZE_SCALES):
            _fail(f"shapes.{shape}.rgb", f"expected one colour per size {tuple(SIZE_SCALES)}")
        if not isinstance(raw["grasps"], dict) or not raw["grasps"]:
            _fail(f"shapes.{shape}.grasps", "expected at least one annotated grasp")
        grasps = {t: _parse_grasp(t, g, shape, dims, f"shapes.{shape}.grasps.{t}")
                  for t, g in raw["grasps"].items()}
        for size, s in SIZE_SCALES.items():
            object_id = f"{shape}_{size}"
            models[object_id] = ObjectModel(
                object_id=object_id, shape=shape, size=size, scale=s,
                dimensions=_scale_dimensions(dims, s),
                rgb=_parse_colour(colours[size], f"shapes.{shape}.rgb.{size}"),
                mass=mass * s ** 3,
                grasps={t: _scaled_grasp(g, shape, dims, s) for t, g in grasps.items()},
            )
    rgbs = np.array([m.rgb for m in models.values()])
    gaps = np.linalg.norm(rgbs[:, None] - rgbs[None], axis=-1) + np.eye(len(rgbs))
    if gaps.min() < 0.15:
        _fail("rgb", "two objects have nearly the same colour")
    return models


def load_catalog_data() -> dict[str, Any]:
    """The packaged catalog JSON, parsed but not validated."""
    package, name = _CATALOG_RESOURCE
    return json.loads(resources.files(package).joinpath(name).read_text(encoding="utf-8"))


_CATALOG: dict[str, ObjectModel] | None = None


def catalog() -> dict[str, ObjectModel]:
    """All object models of the packaged catalog by object id (loaded and validated once)."""
    global _CATALOG
    if _CATALOG is None:
        _CATALOG = parse_catalog(load_catalog_data())
    return dict(_CATALOG)


def get_object(object_id: str) -> ObjectModel:
    models = catalog()
    if object_id not in models:
        raise ValueError(f"unknown object id {object_id!r}; known: {sorted(models)}")
    return models[object_id]


def applicable_grasp_types(object_id: str) -> tuple[str, ...]:
    """Grasp types annotated for an object, in canonical order."""
    return get_object(object_id).grasp_types
