"""Demonstrations, recordings and track streams for the learner tests.

Grasps come from the known-phase minimum-jerk generator of the estimation tests (hand
transport, preshape opening to the maximal aperture, enclose, hold). Recordings are written
as a mocap system would (C3D via ezc3d, Qualisys TSV with its header), tracks as perception
publishes them (proto HandTrack / FingertipTrack / ObjectTrack).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from grasp.demo import Demonstration
from proto import FingertipTrack, HandTrack, ObjectTrack
from tests.estimation_fixtures import known_phase_demo

FINGERTIP_MARKERS = ("RTH", "RIN", "RMI", "RRI", "RPI")
MAPPING = {"hand_back": "RPM", "thumb_side": "RPTS", "pinkie_side": "RPPS",
           "fingertips": list(FINGERTIP_MARKERS), "units": "mm", "hand_length_m": 0.19}


def grasp_demo(rate_hz: float = 100.0, noise_m: float = 0.0, seed: int = 0, markers: bool = False,
               duration: float = 2.6) -> Demonstration:
    return known_phase_demo(rate_hz=rate_hz, noise_m=noise_m, seed=seed, with_markers=markers,
                            duration=duration, lift_after_end=False)


def reversed_demo(demo: Demonstration) -> Demonstration:
    """The same motion played backwards: a release and a return to the start pose."""
    return replace(demo, hand_position=demo.hand_position[::-1].copy(), fingertips=demo.fingertips[::-1].copy(),
                   hand_orientation=None if demo.hand_orientation is None else demo.hand_orientation[::-1].copy(),
                   markers={k: v[::-1].copy() for k, v in demo.markers.items()})


def concatenate(*demos: Demonstration) -> Demonstration:
    dt = demos[0].dt
    n = sum(d.n_frames for d in demos)
    return replace(demos[0], t=np.arange(n) * dt,
                   hand_position=np.concatenate([d.hand_position for d in demos]),
                   fingertips=np.concatenate([d.fingertips for d in demos]),
                   hand_orientation=None,
                   markers={k: np.concatenate([d.markers[k] for d in demos]) for k in demos[0].markers})


def marker_tracks(demo: Demonstration) -> dict[str, np.ndarray]:
    """The eight hand markers of a mocap recording (metres)."""
    out = {"RPM": demo.hand_position, "RPTS": demo.markers["RPTS"], "RPPS": demo.markers["RPPS"]}
    out.update({name: demo.fingertips[:, i] for i, name in enumerate(FINGERTIP_MARKERS)})
    return out


def write_c3d(path: Path, t: np.ndarray, markers_m: dict[str, np.ndarray]) -> Path:
    """A C3D file in millimetres; NaN samples stay NaN (invalid points)."""
    import ezc3d

    names = list(markers_m)
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [1.0 / float(np.median(np.diff(t)))]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(names)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    points = np.ones((4, len(names), len(t)))
    for j, name in enumerate(names):
        points[:3, j] = 1000.0 * markers_m[name].T
    c3d["data"]["points"] = points
    c3d.write(str(path))
    return path


def write_qualisys_tsv(path: Path, t: np.ndarray, markers_m: dict[str, np.ndarray]) -> Path:
    """A QTM 3-D TSV export in millimetres; missing samples written as 0, 0, 0 as QTM does."""
    names = list(markers_m)
    head = [f"NO_OF_FRAMES\t{len(t)}", "NO_OF_CAMERAS\t8", f"NO_OF_MARKERS\t{len(names)}",
            f"FREQUENCY\t{1.0 / float(np.median(np.diff(t))):g}", "NO_OF_ANALOG\t0", "ANALOG_FREQUENCY\t0",
            "DESCRIPTION\t--", "TIME_STAMP\t2026-01-01, 00:00:00.000", "DATA_INCLUDED\t3D",
            "MARKER_NAMES\t" + "\t".join(names),
            "\t".join(["Frame", "Time"] + [f"{n} {a}" for n in names for a in "XYZ"])]
    rows = []
    for i in range(len(t)):
        values = []
        for name in names:
            p = 1000.0 * markers_m[name][i]
            values += ["0.000"] * 3 if not np.isfinite(p).all() else [f"{v:.3f}" for v in p]
        rows.append("\t".join([str(i + 1), f"{t[i] - t[0]:.5f}", *values]))
    path.write_text("\n".join(head + rows) + "\n")
    return path


def with_gaps(markers_m: dict[str, np.ndarray], rate_hz: float, seed: int = 0) -> dict[str, np.ndarray]:
    """Occlusions: 80 ms holes in every fingertip marker, at random places."""
    rng = np.random.default_rng(seed)
    out = {k: v.copy() for k, v in markers_m.items()}
    n = int(0.08 * rate_hz)
    for name in FINGERTIP_MARKERS:
        for start in rng.integers(20, len(out[name]) - 20, size=3):
            out[name][start:start + n] = np.nan
    return out


def track_stream(demo: Demonstration, t0_ns: int = 0, *, lost_fingers: slice | None = None,
                 lost_hand: slice | None = None) -> list:
    """Perception's messages for a stereo demonstration, in publishing order."""
    messages: list = []
    obj = demo.object_position
    for k, t in enumerate(demo.t):
        stamp = t0_ns + int(round(t * 1e9))
        hand_lost = lost_hand is not None and lost_hand.start <= k < lost_hand.stop
        fingers_lost = lost_fingers is not None and lost_fingers.start <= k < lost_fingers.stop
        if obj is not None:
            messages.append(ObjectTrack(stamp_ns=stamp, frame="base", labels=["cylinder_medium"], shapes=["cylinder"],
                                        center=obj[None].copy(), size=np.full((1, 3), 0.06), confidence=np.ones(1)))
        messages.append(FingertipTrack(stamp_ns=stamp, frame="base", position=demo.fingertips[k].copy(),
                                       confidence=np.ones(5), lost=np.full(5, fingers_lost)))
        messages.append(HandTrack(stamp_ns=stamp, frame="base", position=demo.hand_position[k].copy(),
                                  confidence=1.0, lost=hand_lost))
    return messages


def feed(detector, messages: list) -> list:
    """Run messages through a detector as the service does; return its events."""
    events = []
    for m in messages:
        if isinstance(m, ObjectTrack):
            detector.on_objects(m.center, m.labels)
        elif isinstance(m, FingertipTrack):
            detector.on_fingertips(m.stamp_ns, m.position, m.lost)
        else:
            events += detector.on_hand(m.stamp_ns, m.position, m.lost)
    return events
