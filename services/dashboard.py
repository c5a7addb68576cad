"""Rerun dashboards shared by every service (DESIGN §6).

All services log into ONE recording: ``graspcycle up`` hands each the same
``GC_RECORDING_ID`` and the gRPC URL of its viewer (``GC_RERUN``). A service calls
:func:`open_recording` once; it returns ``None`` when dashboards are off, so logging
code reads ``if rec is not None: rec.log(...)`` and costs nothing otherwise.
Timestamps are simulation time on the ``sim_time`` timeline (:func:`set_sim_time`).
"""

from __future__ import annotations

import logging

import rerun as rr

from services.base import ServiceConfig

APPLICATION_ID = "graspcycle"
SIM_TIMELINE = "sim_time"

log = logging.getLogger("services.dashboard")


def open_recording(config: ServiceConfig) -> rr.RecordingStream | None:
    """The service's stream into the shared recording, or ``None`` if ``config.rerun`` is ``none``.

    ``config.rerun`` is a gRPC URL (``rerun+http://host:9876/proxy``) or an ``.rrd`` path.
    """
    target = config.rerun
    if not target or target == "none":
        return None
    recording = rr.RecordingStream(
        APPLICATION_ID,
        recording_id=config.recording_id or None,
        make_default=False,
        make_thread_default=False,
    )
    if target.startswith(("rerun://", "rerun+http://", "rerun+https://", "http://", "https://")):
        recording.connect_grpc(target)
    else:
        recording.save(target)
    log.info("logging dashboards to %s (recording %s)", target, config.recording_id or "new")
    return recording


def set_sim_time(recording: rr.RecordingStream, stamp_ns: int) -> None:
    """Put subsequent logs at simulation time ``stamp_ns`` on the shared timeline."""
    recording.set_time(SIM_TIMELINE, duration=stamp_ns * 1e-9)
