"""One recorded human grasp demonstration (thesis §5.4): the data the learner starts from.

A :class:`Demonstration` holds time stamps, the hand pose trajectory (position, optional
orientation), the five fingertip trajectories (thumb, index, middle, ring, pinkie), optional
named mocap markers (§5.4: ``RPM``, ``RMI``, ``RPTS``, ``RPPS``, ...), where it came from, an
optional label and the subject's hand length. Everything is in metres and seconds, positions in
the robot base frame (or the mocap world frame for offline data).

Missing samples (occlusions, tracker loss) are *gaps*: NaN entries in the arrays. They are
marked explicitly by :meth:`Demonstration.gaps` and filled by :func:`fill_gaps`; every other
value must be finite. :meth:`Demonstration.validate` rejects data from which no primitive
can be learned, with a :class:`DemonstrationError` that says why (too short, non-monotonic
time, NaN outside a gap, a finger missing throughout, millimetres instead of metres).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from scipy.interpolate import PchipInterpolator

N_FINGERS = 5
FINGER_NAMES = ("thumb", "index", "middle", "ring", "pinkie")

Source = Literal["mocap", "stereo", "synthetic"]

MIN_FRAMES = 10
"""Fewest frames a demonstration may have (two estimation subsets of the stereo case)."""
MIN_DURATION_S = 0.3
"""Shortest demonstration accepted: a human grasp takes 0.5–2 s."""
HAND_LENGTH_RANGE_M = (0.10, 0.30)
"""Plausible human hand lengths (wrist crease to middle fingertip); outside this the units
are almost certainly wrong."""
MAX_FINGERTIP_TO_HAND_M = 0.40
"""A fingertip farther than this from the hand position means wrong units or wrong labels."""
MAX_GAP_S = 0.5
"""Longest gap :func:`fill_gaps` bridges by interpolation."""


class DemonstrationError(ValueError):
    """A demonstration from which no primitive can be learned; the message says why."""


@dataclass(frozen=True)
class Demonstration:
    """A grasp demonstration.

    Attributes:
        t: (T,) time stamps in seconds, strictly increasing.
        hand_position: (T, 3) hand position in metres (mocap: marker RPM on the back of the
            hand; markerless: the tracked hand blob, taken as the palm).
        fingertips: (T, 5, 3) fingertip positions in metres, order thumb..pinkie.
        hand_orientation: optional (T, 4) unit quaternions (w, x, y, z) of the hand frame.
        markers: optional named (T, 3) marker trajectories in metres (§5.4 names).
        source: ``"mocap"``, ``"stereo"`` or ``"synthetic"``.
        label: optional grasp-type id given with the demonstration (DESIGN §5 learner).
        hand_length_m: the subject's hand length (wrist to middle fingertip) in metres.
        object_position: optional (3,) position of the grasped object in metres (Eq 5.26).
    """

    t: np.ndarray
    hand_position: np.ndarray
    fingertips: np.ndarray
    hand_orientation: np.ndarray | None = None
    markers: dict[str, np.ndarray] = field(default_factory=dict)
    source: Source = "synthetic"
    label: str | None = None
    hand_length_m: float = 0.19
    object_position: np.ndarray | None = None

    @property
    def n_frames(self) -> int:
        return int(np.asarray(self.t).shape[0])

    @property
    def dt(self) -> float:
        """Median sampling interval in seconds."""
        return float(np.median(np.diff(self.t)))

    def gaps(self) -> dict[str, np.ndarray]:
        """Boolean (T,) masks of missing frames per track: ``hand``, ``thumb`` .. ``pinkie``,
        ``orientation`` and each marker name."""
        out = {"hand": ~np.isfinite(self.hand_position).all(axis=1)}
        for i, name in enumerate(FINGER_NAMES):
            out[name] = ~np.isfinite(self.fingertips[:, i]).all(axis=1)
        if self.hand_orientation is not None:
            out["orientation"] = ~np.isfinite(self.hand_orientation).all(axis=1)
        for name, xyz in self.markers.items():
            out[name] = ~np.isfinite(xyz).all(axis=1)
        return out

    def has_gaps(self) -> bool:
        return any(mask.any() for mask in self.gaps().values())

    def validate(self, allow_gaps: bool = True) -> Demonstration:
        """Check shapes, units and content; return ``self`` or raise :class:`DemonstrationError`.

        A frame that is NaN in all coordinates of a track is a gap; a partly-NaN sample or an
        infinite value is an error. With ``allow_gaps=False`` gaps are errors too.
        """
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1:
            raise DemonstrationError(f"t must be 1-D, got shape {t.shape}")
        n = t.shape[0]
        if n < MIN_FRAMES:
            raise DemonstrationError(f"too short: {n} frames, need at least {MIN_FRAMES}")
        if not np.isfinite(t).all():
            raise DemonstrationError("time stamps contain NaN or inf")
        if np.any(np.diff(t) <= 0.0):
            k = int(np.argmax(np.diff(t) <= 0.0))
            raise DemonstrationError(f"time stamps not strictly increasing at frame {k + 1}")
        if t[-1] - t[0] < MIN_DURATION_S:
            raise DemonstrationError(
                f"too short: {t[-1] - t[0]:.3f} s, need at least {MIN_DURATION_S} s")
        _check_shape("hand_position", self.hand_position, (n, 3))
        _check_shape("fingertips", self.fingertips, (n, N_FINGERS, 3))
        if self.hand_orientation is not None:
            _check_shape("hand_orientation", self.hand_orientation, (n, 4))
        for name, xyz in self.markers.items():
            _check_shape(f"marker {name}", xyz, (n, 3))
        if self.source not in ("mocap", "stereo", "synthetic"):
            raise DemonstrationError(f"unknown source {self.source!r}")
        lo, hi = HAND_LENGTH_RANGE_M
        if not (np.isfinite(self.hand_length_m) and lo <= self.hand_length_m <= hi):
            hint = " (millimetres instead of metres?)" if self.hand_length_m > 1.0 else ""
            raise DemonstrationError(
                f"hand length {self.hand_length_m!r} m outside [{lo}, {hi}] m{hint}")
        if self.object_position is not None:
            _check_shape("object_position", self.object_position, (3,))
            if not np.isfinite(self.object_position).all():
                raise DemonstrationError("object_position is not finite")

        tracks = {"hand": self.hand_position,
                  **{f: self.fingertips[:, i] for i, f in enumerate(FINGER_NAMES)},
                  **self.markers}
        if self.hand_orientation is not None:
            tracks["orientation"] = self.hand_orientation
        for name, values in tracks.items():
            finite = np.isfinite(values)
            partial = finite.any(axis=1) & ~finite.all(axis=1)
            if partial.any() or np.isinf(values).any():
                raise DemonstrationError(
                    f"{name}: non-finite values outside gaps (frame {int(np.argmax(partial))})")
            missing = ~finite.all(axis=1)
            if missing.all():
                raise DemonstrationError(f"{name}: missing in every frame")
            if missing.any() and not allow_gaps:
                raise DemonstrationError(f"{name}: {int(missing.sum())} frames missing")

        valid = np.isfinite(self.hand_position).all(axis=1)[:, None] & \
            np.isfinite(self.fingertips).all(axis=2)
        spread = np.linalg.norm(self.fingertips - self.hand_position[:, None, :], axis=2)
        if np.nanmax(np.where(valid, spread, np.nan)) > MAX_FINGERTIP_TO_HAND_M:
            raise DemonstrationError(
                f"a fingertip lies {np.nanmax(np.where(valid, spread, np.nan)):.3g} units from the "
                f"hand (> {MAX_FINGERTIP_TO_HAND_M} m): millimetres instead of metres, "
                "or mislabelled tracks?")
        if self.hand_orientation is not None:
            q = self.hand_orientation[np.isfinite(self.hand_orientation).all(axis=1)]
            if np.any(np.abs(np.linalg.norm(q, axis=1) - 1.0) > 1e-3):
                raise DemonstrationError("hand_orientation quaternions are not unit length")
        return self

    def slice(self, start: int, stop: int) -> Demonstration:
        """Frames ``start:stop`` as a new demonstration."""
        return replace(
            self, t=self.t[start:stop], hand_position=self.hand_position[start:stop],
            fingertips=self.fingertips[start:stop],
            hand_orientation=None if self.hand_orientation is None
            else self.hand_orientation[start:stop],
            markers={k: v[start:stop] for k, v in self.markers.items()})

    def to_dict(self) -> dict:
        """JSON-serialisable form (lists; NaN gaps as ``None``)."""
        def arr(a: np.ndarray | None):
            if a is None:
                return None
            return np.where(np.isfinite(a), a, np.nan).tolist()
        return {"t": self.t.tolist(), "hand_position": _nan_to_none(arr(self.hand_position)),
                "fingertips": _nan_to_none(arr(self.fingertips)),
                "hand_orientation": _nan_to_none(arr(self.hand_orientation)),
                "markers": {k: _nan_to_none(arr(v)) for k, v in self.markers.items()},
                "source": self.source, "label": self.label, "hand_length_m": self.hand_length_m,
                "object_position": None if self.object_position is None
                else self.object_position.tolist()}

    @classmethod
    def from_dict(cls, data: dict) -> Demonstration:
        """Inverse of :meth:`to_dict`; does not validate."""
        def arr(a):
            return None if a is None else np.array(_none_to_nan(a), dtype=float)
        return cls(t=np.asarray(data["t"], dtype=float), hand_position=arr(data["hand_position"]),
                   fingertips=arr(data["fingertips"]),
                   hand_orientation=arr(data.get("hand_orientation")),
                   markers={k: arr(v) for k, v in (data.get("markers") or {}).items()},
                   source=data.get("source", "synthetic"), label=data.get("label"),
                   hand_length_m=float(data.get("hand_length_m", 0.19)),
                   object_position=arr(data.get("object_position")))


def _check_shape(name: str, value: np.ndarray, shape: tuple[int, ...]) -> None:
    a = np.asarray(value)
    if a.shape != shape:
        raise DemonstrationError(f"{name} must have shape {shape}, got {a.shape}")
    if not np.issubdtype(a.dtype, np.number):
        raise DemonstrationError(f"{name} must be numeric, got dtype {a.dtype}")


def _nan_to_none(x):
    if isinstance(x, list):
        return [_nan_to_none(v) for v in x]
    if isinstance(x, float) and np.isnan(x):
        return None
    return x


def _none_to_nan(x):
    if isinstance(x, list):
        return [_none_to_nan(v) for v in x]
    return np.nan if x is None else x


def _fill_track(t: np.ndarray, values: np.ndarray, name: str, max_gap_s: float) -> np.ndarray:
    """Bridge the NaN frames of one (T, d) track by shape-preserving cubic (PCHIP)
    interpolation over the valid frames; leading/trailing gaps take the nearest valid sample."""
    valid = np.isfinite(values).all(axis=1)
    if valid.all():
        return values
    if valid.sum() < 2:
        raise DemonstrationError(f"{name}: fewer than two valid frames, cannot fill gaps")
    idx = np.flatnonzero(valid)
    inner = np.flatnonzero(~valid)
    inner = inner[(inner > idx[0]) & (inner < idx[-1])]
    if inner.size:
        nxt = idx[np.searchsorted(idx, inner)]
        prv = idx[np.searchsorted(idx, inner) - 1]
        longest = float(np.max(t[nxt] - t[prv]))
        if longest > max_gap_s:
            raise DemonstrationError(
                f"{name}: gap of {longest:.3f} s exceeds {max_gap_s} s, will not interpolate")
    filled = values.copy()
    filled[~valid] = PchipInterpolator(t[idx], values[idx], axis=0, extrapolate=False)(t[~valid])
    filled[: idx[0]] = values[idx[0]]
    filled[idx[-1] + 1:] = values[idx[-1]]
    return filled


def implausible_jumps(positions: np.ndarray, half_window: int = 3, tolerance_m: float = 0.08) -> np.ndarray:
    """(T,) True where a track sample lies more than ``tolerance_m`` from the median of its
    ``half_window`` neighbours on either side (a Hampel filter with a fixed threshold), the worst
    sample removed first and the rest judged again without it.

    A tracker that jumps to another skin blob for a few frames moves the hand 0.3–0.7 m in 40 ms,
    which no hand does; one speed or Tend from such a glitch cuts the demonstration in the wrong
    place. The neighbours' median moves with the hand, a few millimetres off it at human
    accelerations (25 Hz), so a true sample stays well within 8 cm; a glitch of up to
    ``half_window`` consecutive samples is caught, and removing the worst first keeps it from
    pulling its good neighbours' medians away. Marked samples become gaps (NaN) for
    :func:`fill_gaps`; gaps already in the track are ignored.
    """
    x = np.array(positions, dtype=float)
    n = len(x)
    out = np.zeros(n, dtype=bool)
    while True:
        deviation = np.zeros(n)
        for k in np.flatnonzero(np.isfinite(x).all(axis=1)):
            around = np.r_[max(0, k - half_window):k, k + 1:min(n, k + half_window + 1)]
            neighbours = x[around][np.isfinite(x[around]).all(axis=1)]
            if len(neighbours) >= half_window:
                deviation[k] = np.linalg.norm(x[k] - np.median(neighbours, axis=0))
        worst = int(np.argmax(deviation))
        if deviation[worst] <= tolerance_m:
            return out
        out[worst] = True
        x[worst] = np.nan


def fill_gaps(demo: Demonstration, max_gap_s: float = MAX_GAP_S) -> Demonstration:
    """Return a copy of ``demo`` with every gap filled (PCHIP over the valid frames).

    The hand track is filled first; a fingertip's gaps are filled in its offset from the hand, so
    a fingertip lost before the end (a tracker loses fingers as they close around the object)
    moves on with the hand at its last seen offset instead of staying where it was lost while the
    hand travels on (half a metre off after a fast reach, which made the hand frame and every
    in-hand configuration after it garbage). The offset is a world-frame vector: the hand's
    rotation during the gap is not known to a markerless tracker.

    Raises :class:`DemonstrationError` if a track is missing throughout or a gap is longer
    than ``max_gap_s`` seconds. Filled quaternions are re-normalised.
    """
    demo.validate(allow_gaps=True)
    t = demo.t
    hand = _fill_track(t, demo.hand_position, "hand", max_gap_s)
    tips = np.stack([hand + _fill_track(t, demo.fingertips[:, i] - hand, FINGER_NAMES[i], max_gap_s)
                     for i in range(N_FINGERS)], axis=1)
    quat = None
    if demo.hand_orientation is not None:
        q = demo.hand_orientation.copy()
        valid = np.isfinite(q).all(axis=1)
        qv = q[valid]
        flip = np.concatenate([[1.0], np.sign(np.sum(qv[1:] * qv[:-1], axis=1))])
        q[valid] = qv * np.cumprod(flip)[:, None]
        quat = _fill_track(t, q, "orientation", max_gap_s)
        quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    markers = {k: _fill_track(t, v, k, max_gap_s) for k, v in demo.markers.items()}
    return replace(demo, hand_position=hand, fingertips=tips, hand_orientation=quat,
                   markers=markers)


HAND_MARKER = "RPM"
FINGERTIP_MARKERS = ("RTH", "RIN", "RMI", "RRI", "RPI")
"""Default marker mapping (§5.4): RPM on the back of the hand, one marker per fingertip nail
in fingertip order (RMI is the middle-finger marker of Eq 5.23)."""


def from_marker_tracks(t: np.ndarray, markers: dict[str, np.ndarray], *, hand_length_m: float,
                       hand_marker: str = HAND_MARKER,
                       fingertip_markers: tuple[str, ...] = FINGERTIP_MARKERS,
                       label: str | None = None,
                       object_position: np.ndarray | None = None) -> Demonstration:
    """A mocap demonstration from named marker trajectories (m; NaN = gap) and a marker mapping:
    the hand position is ``hand_marker``, the fingertips the five ``fingertip_markers``."""
    missing = [m for m in (hand_marker, *fingertip_markers) if m not in markers]
    if missing:
        raise DemonstrationError(f"marker mapping names markers not in the data: {missing}")
    if len(fingertip_markers) != N_FINGERS:
        raise DemonstrationError(f"need {N_FINGERS} fingertip markers, got {len(fingertip_markers)}")
    arrays = {k: np.asarray(v, dtype=float) for k, v in markers.items()}
    return Demonstration(
        t=np.asarray(t, dtype=float), hand_position=arrays[hand_marker],
        fingertips=np.stack([arrays[m] for m in fingertip_markers], axis=1), markers=arrays,
        source="mocap", label=label, hand_length_m=float(hand_length_m),
        object_position=None if object_position is None else np.asarray(object_position, float))
