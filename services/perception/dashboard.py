"""Perception's Rerun panels (DESIGN §6): camera views with fingertips and particles, the Hough
space and edge map of each foveal view, and the 3-D tracks. Logging is skipped entirely when
dashboards are off (``recording is None``)."""

from __future__ import annotations

import cv2
import numpy as np
import rerun as rr

from proto import CameraFrame
from services.dashboard import set_sim_time
from services.perception.pipeline import EYES, Perception, PerceptionResult

FINGER_COLOURS = np.array([[0, 200, 0], [120, 200, 255], [0, 0, 200], [255, 100, 200], [220, 0, 0]], np.uint8)
"""Thumb green, index light blue, middle dark blue, ring pink, pinkie red (thesis Fig 8.2)."""


def log_set(recording: rr.RecordingStream | None, stamp_ns: int, frames: dict[str, CameraFrame],
            result: PerceptionResult, perception: Perception) -> None:
    """Log one processed camera set."""
    if recording is None:
        return
    set_sim_time(recording, stamp_ns)
    for name, frame in frames.items():
        small = frame.image[::2, ::2]
        recording.log(f"perception/{name}/image", rr.Image(small))
    for i, eye in enumerate(EYES):
        view = result.views.get(eye)
        tracker = perception.trackers[eye]
        base = f"perception/{eye}_foveal"
        if view is not None and view.initialised:
            recording.log(f"{base}/fingertips", rr.Points2D(view.uv / 2, radii=view.radius / 2, colors=FINGER_COLOURS,
                                                              labels=["thumb", "index", "middle", "ring", "pinkie"]))
        debug = tracker.debug
        if debug.particles is not None:
            recording.log(f"{base}/particles", rr.Points2D(debug.particles[::6].reshape(-1, 2) / 2, radii=0.5,
                                                             colors=np.tile(FINGER_COLOURS, (len(debug.particles[::6]), 1))))
        if debug.hough is not None and debug.hough.size:
            h = debug.hough
            recording.log(f"perception/{eye}_hough", rr.Image(cv2.convertScaleAbs(h, alpha=255.0 / max(float(h.max()), 1e-9))))
        if debug.edges is not None:
            recording.log(f"perception/{eye}_edges", rr.Image(debug.edges.astype(np.uint8) * 255))
    if not result.hand.lost:
        recording.log("world/perception/hand", rr.Points3D(result.hand.position[None], radii=0.02, colors=[[230, 170, 140]]))
    tips = result.fingertips
    if (~tips.lost).any():
        recording.log("world/perception/fingertips", rr.Points3D(tips.position[~tips.lost], radii=0.008,
                                                                   colors=FINGER_COLOURS[~tips.lost]))
    if result.objects is not None and len(result.objects.labels):
        recording.log("world/perception/objects", rr.Points3D(result.objects.center, radii=0.01,
                                                                labels=result.objects.labels))
    for marker in result.markers:
        recording.log(f"world/perception/marker_{marker.side}", rr.Points3D(marker.position[None], radii=0.012,
                                                                            colors=[[255, 0, 0]]))
