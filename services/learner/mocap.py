"""Recorded mocap demonstrations: C3D and Qualisys TSV readers and the marker mapping.

A recording is a set of named marker trajectories. The **marker mapping** (a small JSON
file, documented with an example in the README, "Learner: marker mapping") says which
marker is the back of the hand (RPM of thesis §5.4), the two hand sides (RPTS thumb side,
RPPS pinkie side), each fingertip in the order thumb, index, middle, ring, pinkie, and
optionally an object marker; the length unit of the file; the axis convention (which file
axis becomes x, y and z of graspcycle's frame); and the subject's hand length. A missing
sample is a gap (NaN): C3D marks it with NaN (ezc3d) or a negative residual, Qualisys
with an empty field or an all-zero triple.

:func:`to_demonstration` turns a recording and a mapping into a
:class:`grasp.demo.Demonstration` in metres whose ``markers`` carry the four hand markers
under the names of thesis §5.4 (``grasp.humanhand.MARKER_NAMES``: ``RPM``, ``RPTS``, ``RPPS``
and the fingertips ``RTH``, ``RIN``, ``RMI``, ``RRI``, ``RPI``), so the hand frame comes from
Eq 5.23; a mapped object marker is kept as the track ``object`` (where the object is in each
frame, so the grasps can be found by the hand approaching it) and its first position is the
demonstration's ``object_position``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from grasp.demo import FINGERTIP_MARKERS, HAND_MARKER, Demonstration, from_marker_tracks

UNITS_TO_M = {"m": 1.0, "cm": 0.01, "mm": 0.001}
OBJECT_MARKER = "object"
"""Name of the mapped object marker's track in ``Demonstration.markers`` (when the mapping has one)."""
AXIS_NAMES = ("x", "y", "z")
MAX_MARKER_FRAMES = 2_000_000
"""Refuse recordings larger than this (frames × markers), a corrupt header otherwise
allocates without bound."""


class MocapError(ValueError):
    """A recording or mapping file that cannot be read; the message says why and where."""


@dataclass(frozen=True)
class Recording:
    """Named marker trajectories: ``t`` (T,) seconds, ``markers`` name → (T, 3) in file units."""

    t: np.ndarray
    markers: dict[str, np.ndarray]
    units: str | None
    """The unit the file declares (C3D ``POINT:UNITS``), None if it declares none."""
    source: str
    """``c3d`` or ``qualisys_tsv``."""
    path: str = ""


@dataclass(frozen=True)
class MarkerMapping:
    """Which recorded marker is which part of the hand, and how to read the numbers.

    ``axes`` gives, for graspcycle's x, y and z in turn, the file axis it is
    (``"x"``, ``"-z"``, …); the three must form a proper rotation.
    """

    hand_back: str
    thumb_side: str
    pinkie_side: str
    fingertips: tuple[str, str, str, str, str]
    units: str | None = None
    """Overrides the unit the file declares; one of m, cm, mm."""
    axes: tuple[str, str, str] = ("x", "y", "z")
    hand_length_m: float = 0.19
    object_marker: str | None = None
    label: str | None = None
    """Grasp type shown in every recording read with this mapping (optional)."""
    extra: dict = field(default_factory=dict)

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) matrix taking file coordinates to graspcycle coordinates."""
        return axes_matrix(self.axes)

    @classmethod
    def from_dict(cls, data: object, where: str = "mapping") -> MarkerMapping:
        if not isinstance(data, dict):
            raise MocapError(f"{where}: expected a JSON object, got {type(data).__name__}")
        known = {"hand_back", "thumb_side", "pinkie_side", "fingertips", "units", "axes",
                 "hand_length_m", "object", "label"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise MocapError(f"{where}: unknown keys {unknown}; known: {sorted(known)}")
        for key in ("hand_back", "thumb_side", "pinkie_side", "fingertips"):
            if key not in data:
                raise MocapError(f"{where}: missing key {key!r}")
        tips = data["fingertips"]
        if not (isinstance(tips, list) and len(tips) == 5 and all(isinstance(n, str) and n for n in tips)):
            raise MocapError(f"{where}: 'fingertips' must list five marker names (thumb, index, middle, ring, pinkie)")
        names = [data["hand_back"], data["thumb_side"], data["pinkie_side"], *tips]
        if not all(isinstance(n, str) and n for n in names):
            raise MocapError(f"{where}: marker names must be non-empty strings")
        if len(set(names)) != len(names):
            raise MocapError(f"{where}: a marker is mapped twice")
        units = data.get("units")
        if units is not None and units not in UNITS_TO_M:
            raise MocapError(f"{where}: units must be one of {sorted(UNITS_TO_M)}, got {units!r}")
        axes = tuple(data.get("axes", ("x", "y", "z")))
        try:
            axes_matrix(axes)
        except MocapError as exc:
            raise MocapError(f"{where}: {exc}") from None
        hand_length = data.get("hand_length_m", 0.19)
        if not isinstance(hand_length, (int, float)) or not 0.10 <= float(hand_length) <= 0.30:
            raise MocapError(f"{where}: hand_length_m must be a number in [0.10, 0.30] m, got {hand_length!r}")
        obj = data.get("object")
        if obj is not None and (not isinstance(obj, str) or not obj):
            raise MocapError(f"{where}: 'object' must be a marker name")
        label = data.get("label")
        if label is not None and not isinstance(label, str):
            raise MocapError(f"{where}: 'label' must be a grasp-type id")
        return cls(hand_back=data["hand_back"], thumb_side=data["thumb_side"],
                   pinkie_side=data["pinkie_side"], fingertips=tuple(tips), units=units,
                   axes=axes, hand_length_m=float(hand_length), object_marker=obj, label=label)

    @classmethod
    def load(cls, path: str | Path) -> MarkerMapping:
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise MocapError(f"{path}: cannot read the marker mapping: {exc}") from None
        return cls.from_dict(data, where=str(path))

    def to_dict(self) -> dict:
        out = {"hand_back": self.hand_back, "thumb_side": self.thumb_side,
               "pinkie_side": self.pinkie_side, "fingertips": list(self.fingertips),
               "axes": list(self.axes), "hand_length_m": self.hand_length_m}
        if self.units is not None:
            out["units"] = self.units
        if self.object_marker is not None:
            out["object"] = self.object_marker
        if self.label is not None:
            out["label"] = self.label
        return out


def axes_matrix(axes: tuple[str, ...] | list[str]) -> np.ndarray:
    """Rotation taking file coordinates to ours: row i picks (and signs) the file axis ``axes[i]``."""
    if len(axes) != 3 or not all(isinstance(a, str) for a in axes):
        raise MocapError(f"axes must be three entries like ['x', '-z', 'y'], got {axes!r}")
    R = np.zeros((3, 3))
    for row, spec in enumerate(axes):
        sign = -1.0 if spec.startswith("-") else 1.0
        name = spec.lstrip("+-")
        if name not in AXIS_NAMES:
            raise MocapError(f"axes: {spec!r} is not one of x, y, z, -x, -y, -z")
        R[row, AXIS_NAMES.index(name)] = sign
    if not np.isclose(np.linalg.det(R), 1.0):
        raise MocapError(f"axes {list(axes)} do not form a right-handed frame (a mirror or a repeated axis)")
    return R


# --------------------------------------------------------------------------- readers


def read_c3d(path: str | Path) -> Recording:
    """Read the 3-D points of a C3D file (ezc3d); invalid samples become NaN."""
    import ezc3d

    path = Path(path)
    if not path.is_file():
        raise MocapError(f"{path}: no such file")
    try:
        c3d = ezc3d.c3d(str(path))
    except Exception as exc:  # ezc3d raises RuntimeError/IOError with its own messages
        raise MocapError(f"{path}: not a readable C3D file: {exc}") from None
    params = c3d["parameters"]["POINT"]
    labels = [str(s).strip() for s in params["LABELS"]["value"]]
    rate = float(np.asarray(params["RATE"]["value"]).ravel()[0])
    units = None
    if "UNITS" in params and len(params["UNITS"]["value"]):
        units = str(params["UNITS"]["value"][0]).strip().lower() or None
    points = np.asarray(c3d["data"]["points"], dtype=float)
    if points.ndim != 3 or points.shape[1] != len(labels):
        raise MocapError(f"{path}: point data of shape {points.shape} does not match {len(labels)} labels")
    if not rate > 0:
        raise MocapError(f"{path}: POINT:RATE {rate} is not positive")
    xyz = points[:3].transpose(2, 1, 0).copy()  # (T, M, 3)
    residuals = c3d["data"].get("meta_points", {}).get("residuals")
    if residuals is not None and np.shape(residuals)[1:] == (len(labels), xyz.shape[0]):
        xyz[np.asarray(residuals)[0].T < 0] = np.nan
    first = int(c3d["header"]["points"]["first_frame"])
    t = (first + np.arange(xyz.shape[0])) / rate
    return Recording(t=t, markers=_by_name(labels, xyz, path), units=units, source="c3d", path=str(path))


def read_qualisys_tsv(path: str | Path) -> Recording:
    """Read a Qualisys Track Manager 3-D TSV export (header keys then tab-separated frames).

    The header must give ``NO_OF_FRAMES``, ``FREQUENCY`` and ``MARKER_NAMES``; an optional
    column-name row (``Frame``, ``Time``, ``NAME X`` …) and Frame/Time columns are recognised.
    Empty fields and all-zero triples are gaps.
    """
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8", errors="strict").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise MocapError(f"{path}: cannot read: {exc}") from None
    header: dict[str, list[str]] = {}
    row = 0
    while row < len(lines):
        fields = lines[row].rstrip("\r").split("\t")
        key = fields[0].strip()
        if not key or not key.replace("_", "").isalpha() or not key.isupper():
            break
        header[key] = [f.strip() for f in fields[1:]]
        row += 1
    for key in ("NO_OF_FRAMES", "FREQUENCY", "MARKER_NAMES"):
        if key not in header:
            raise MocapError(f"{path}: header lacks {key} (is this a Qualisys 3-D TSV export?)")
    try:
        n_frames = int(header["NO_OF_FRAMES"][0])
        rate = float(header["FREQUENCY"][0])
    except (IndexError, ValueError):
        raise MocapError(f"{path}: NO_OF_FRAMES and FREQUENCY must be numbers") from None
    names = [n for n in header["MARKER_NAMES"] if n]
    if not names or len(set(names)) != len(names):
        raise MocapError(f"{path}: MARKER_NAMES must list distinct names")
    if not rate > 0 or n_frames < 1 or n_frames * len(names) > MAX_MARKER_FRAMES:
        raise MocapError(f"{path}: implausible header: {n_frames} frames of {len(names)} markers at {rate} Hz")
    declared_units = header.get("UNITS", [None])[0]
    leading = 0
    if row < len(lines) and lines[row].split("\t")[0].strip().lower() == "frame":
        columns = [c.strip().lower() for c in lines[row].split("\t")]
        leading = sum(1 for c in columns[:2] if c in ("frame", "time"))
        row += 1
    data = [ln for ln in lines[row:] if ln.strip()]
    if len(data) != n_frames:
        raise MocapError(f"{path}: header says {n_frames} frames, the file has {len(data)}")
    xyz = np.full((n_frames, len(names), 3), np.nan)
    width = leading + 3 * len(names)
    for i, line in enumerate(data):
        fields = line.rstrip("\r").split("\t")
        if len(fields) < width:
            fields += [""] * (width - len(fields))
        try:
            values = [float(f) if f.strip() else np.nan for f in fields[leading:width]]
        except ValueError as exc:
            raise MocapError(f"{path}: frame {i + 1}: {exc}") from None
        xyz[i] = np.asarray(values).reshape(len(names), 3)
    xyz[np.all(xyz == 0.0, axis=2)] = np.nan
    xyz[~np.isfinite(xyz).all(axis=2)] = np.nan
    t = np.arange(n_frames) / rate
    return Recording(t=t, markers=_by_name(names, xyz, path), units=declared_units.lower() if declared_units else None,
                     source="qualisys_tsv", path=str(path))


def read_recording(path: str | Path) -> Recording:
    """Read a C3D (``.c3d``) or Qualisys TSV (``.tsv``) file by its extension."""
    suffix = Path(path).suffix.lower()
    if suffix == ".c3d":
        return read_c3d(path)
    if suffix in (".tsv", ".txt"):
        return read_qualisys_tsv(path)
    raise MocapError(f"{path}: unknown recording format {suffix!r} (expected .c3d or .tsv)")


def _by_name(labels: list[str], xyz: np.ndarray, path: Path) -> dict[str, np.ndarray]:
    if len(set(labels)) != len(labels):
        raise MocapError(f"{path}: duplicate marker labels")
    return {name: xyz[:, j] for j, name in enumerate(labels)}


# --------------------------------------------------------------------------- mapping


def to_demonstration(recording: Recording, mapping: MarkerMapping, hand_length_m: float | None = None
                     ) -> Demonstration:
    """The mapped, unit-converted, re-oriented demonstration of a recording (gaps stay NaN)."""
    units = mapping.units or recording.units
    if units is None:
        raise MocapError(f"{recording.path}: the file declares no length unit; give 'units' in the mapping")
    if units not in UNITS_TO_M:
        raise MocapError(f"{recording.path}: unit {units!r} is not one of {sorted(UNITS_TO_M)}; set 'units' in the mapping")
    wanted = [mapping.hand_back, mapping.thumb_side, mapping.pinkie_side, *mapping.fingertips]
    if mapping.object_marker:
        wanted.append(mapping.object_marker)
    missing = [n for n in wanted if n not in recording.markers]
    if missing:
        raise MocapError(f"{recording.path}: markers {missing} not in the recording "
                         f"(it has {sorted(recording.markers)[:12]}…)")
    scale, R = UNITS_TO_M[units], mapping.rotation

    def track(name: str) -> np.ndarray:
        return scale * recording.markers[name] @ R.T

    canonical = {HAND_MARKER: track(mapping.hand_back), "RPTS": track(mapping.thumb_side),
                 "RPPS": track(mapping.pinkie_side)}
    canonical.update({ours: track(theirs) for ours, theirs in zip(FINGERTIP_MARKERS, mapping.fingertips)})
    obj = None
    if mapping.object_marker:
        o = track(mapping.object_marker)
        valid = np.isfinite(o).all(axis=1)
        if valid.any():
            obj = o[np.flatnonzero(valid)[0]]
            canonical[OBJECT_MARKER] = o
    return from_marker_tracks(recording.t, canonical, hand_length_m=float(hand_length_m or mapping.hand_length_m),
                              label=mapping.label, object_position=obj)
