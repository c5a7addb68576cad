"""Export a demonstration's ground truth as a C3D mocap file (issue item 6, thesis §5.4).

The markers are those of :mod:`grasp.humanhand` (``MARKER_NAMES``: back of the hand, thumb and
pinkie side of the hand, one per fingertip), written in millimetres in the world frame at the
motion's sample rate, as a Vicon or Qualisys system would record them.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import ezc3d
import numpy as np


def write_markers_c3d(path: str | Path, markers_m: np.ndarray, rate_hz: float, labels: Sequence[str]) -> Path:
    """Write marker trajectories ``markers_m`` (frames, markers, 3; metres) to a C3D file (mm)."""
    markers_m = np.asarray(markers_m, float)
    if markers_m.ndim != 3 or markers_m.shape[2] != 3 or markers_m.shape[1] != len(labels):
        raise ValueError(f"markers must be (frames, {len(labels)}, 3), got {markers_m.shape}")
    if not np.isfinite(markers_m).all():
        raise ValueError("marker trajectories contain NaN or Inf")
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate must be positive, got {rate_hz}")
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [float(rate_hz)]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = list(labels)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    frames = markers_m.shape[0]
    points = np.ones((4, len(labels), frames))
    points[:3] = np.transpose(markers_m * 1000.0, (2, 1, 0))
    c3d["data"]["points"] = points
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    c3d.write(str(path))
    return path


def read_markers_c3d(path: str | Path) -> tuple[np.ndarray, float, list[str]]:
    """Read back (markers in metres (frames, markers, 3), rate in Hz, labels) from a C3D file."""
    c3d = ezc3d.c3d(str(path))
    units = c3d["parameters"]["POINT"]["UNITS"]["value"]
    scale = 0.001 if (units and units[0].strip().lower() == "mm") else 1.0
    points = c3d["data"]["points"][:3]
    return (
        np.transpose(points, (2, 1, 0)) * scale,
        float(c3d["parameters"]["POINT"]["RATE"]["value"][0]),
        [label.strip() for label in c3d["parameters"]["POINT"]["LABELS"]["value"]],
    )
