"""Perception's Rerun panels (DESIGN §6): the four camera views with the hand blob (wide) and the
tracked fingertips and particles (foveal) drawn over them, the Hough space and edge map of each
foveal view, the 3-D tracks in the base frame, and the observed grip aperture over time. Entity
paths come from :mod:`services.dashboard`. Logging is skipped entirely when dashboards are off
(``recording is None``)."""

from __future__ import annotations

import cv2
import numpy as np
import rerun as rr

from proto import CameraFrame
from services import dashboard as paths
from services.dashboard import set_sim_time
from services.perception.pipeline import EYES, Perception, PerceptionResult

FINGER_COLOURS = np.array([[0, 200, 0], [120, 200, 255], [0, 0, 200], [255, 100, 200], [220, 0, 0]], np.uint8)
"""Thumb green, index light blue, middle dark blue, ring pink, pinkie red (thesis Fig 8.2)."""
SCALE = 2
"""Camera images are logged at half resolution; overlays are divided by the same factor."""
THUMB, INDEX = 0, 1


def grip_aperture_m(result: PerceptionResult) -> float | None:
    """Thumb–index fingertip distance of the observed hand (m), or None unless both are tracked."""
    tips = result.fingertips
    if tips.lost[THUMB] or tips.lost[INDEX]:
        return None
    return float(np.linalg.norm(tips.position[THUMB] - tips.position[INDEX]))


def log_set(recording: rr.RecordingStream | None, stamp_ns: int, frames: dict[str, CameraFrame],
            result: PerceptionResult, perception: Perception) -> None:
    """Log one processed camera set."""
    if recording is None:
        return
    set_sim_time(recording, stamp_ns)
    for name, frame in frames.items():
        recording.log(paths.camera_image(name), rr.Image(frame.image[::SCALE, ::SCALE]))
    hand = result.hand
    for i, eye in enumerate(EYES):
        if not hand.lost:
            recording.log(f"{paths.camera(f'{eye}_wide')}/hand",
                          rr.Points2D(hand.uv[i][None] / SCALE, radii=4, colors=[[230, 170, 140]], labels=["hand"]))
        view = result.views.get(eye)
        tracker = perception.trackers[eye]
        foveal = paths.camera(f"{eye}_foveal")
        if view is not None and view.initialised:
            recording.log(f"{foveal}/fingertips", rr.Points2D(view.uv / SCALE, radii=view.radius / SCALE,
                                                              colors=FINGER_COLOURS,
                                                              labels=["thumb", "index", "middle", "ring", "pinkie"]))
        debug = tracker.debug
        if debug.particles is not None:
            recording.log(f"{foveal}/particles", rr.Points2D(debug.particles[::6].reshape(-1, 2) / SCALE, radii=0.5,
                                                             colors=np.tile(FINGER_COLOURS, (len(debug.particles[::6]), 1))))
        if debug.hough is not None and debug.hough.size:
            h = debug.hough
            recording.log(paths.hough(eye), rr.Image(cv2.convertScaleAbs(h, alpha=255.0 / max(float(h.max()), 1e-9))))
        if debug.edges is not None:
            recording.log(paths.edges(eye), rr.Image(debug.edges.astype(np.uint8) * 255))
    if not hand.lost:
        recording.log(paths.PERCEIVED_HAND, rr.Points3D(hand.position[None], radii=0.02, colors=[[230, 170, 140]]))
    tips = result.fingertips
    if (~tips.lost).any():
        recording.log(paths.PERCEIVED_FINGERTIPS, rr.Points3D(tips.position[~tips.lost], radii=0.008,
                                                              colors=FINGER_COLOURS[~tips.lost]))
    aperture = grip_aperture_m(result)
    if aperture is not None:
        recording.log(paths.GRIP_APERTURE, rr.Scalars(aperture * 1e3))
    if result.objects is not None and len(result.objects.labels):
        recording.log(paths.PERCEIVED_OBJECTS, rr.Points3D(result.objects.center, radii=0.01,
                                                           labels=result.objects.labels))
    for track in result.markers:
        recording.log(paths.marker(track.side), rr.Points3D(track.position[None], radii=0.012, colors=[[255, 0, 0]]))
