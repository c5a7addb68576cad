"""The executor's Rerun panels (DESIGN §6): planned vs executed hand path and fingertip targets
(robot base frame), servoing error, coupling force and phase over time, and the grasp results
as text logs. Entity paths come from :mod:`services.dashboard`. Nothing is logged when
dashboards are off (``recording is None``)."""

from __future__ import annotations

import numpy as np
import rerun as rr

from proto import GraspResult
from services import dashboard as paths
from services.dashboard import open_recording, set_sim_time

__all__ = ["open_recording", "log_tick", "log_result"]

PHASES = ("plan", "ready", "approach", "servo", "close", "lift", "hold", "done", "abort")


def log_tick(recording: rr.RecordingStream | None, stamp_ns: int, controller, out) -> None:
    """One control tick: phase, servo error, coupling force; the paths once per camera period."""
    if recording is None:
        return
    set_sim_time(recording, stamp_ns)
    recording.log(paths.EXECUTOR_PHASE, rr.Scalars(float(PHASES.index(out.phase)) if out.phase in PHASES else -1.0))
    recording.log(paths.SERVO_ERROR, rr.Scalars(out.hand_error_m * 1e3))
    recording.log(paths.COUPLING_FORCE, rr.Scalars(out.coupling_force))
    log = controller.log
    if log["t"] and len(log["t"]) % 4 == 0:
        recording.log(paths.PLANNED_HAND_PATH, rr.LineStrips3D([np.array(log["planned"])], colors=[[0, 160, 255]]))
        recording.log(paths.EXECUTED_HAND_PATH, rr.LineStrips3D([np.array(log["executed"])], colors=[[255, 160, 0]]))
        recording.log(paths.FINGERTIP_TARGETS, rr.Points3D(log["fingertips"][-1], radii=0.006))


def log_result(recording: rr.RecordingStream | None, stamp_ns: int, result: GraspResult) -> None:
    if recording is None:
        return
    set_sim_time(recording, stamp_ns)
    text = (f"grasp {result.request_id}: {'success' if result.success else 'failed'} in {result.phase}"
            f"{' — ' + result.reason if result.reason else ''}; hand error {result.final_hand_error_m * 1e3:.1f} mm")
    recording.log(paths.EXECUTOR_LOG, rr.TextLog(text, level="INFO" if result.success else "WARN"))
