"""Rerun dashboards shared by every service (DESIGN §6): one recording, its entity paths, its blueprint.

All services log into ONE recording: ``graspcycle up`` hands each the same
``GC_RECORDING_ID`` and the gRPC URL of its viewer (``GC_RERUN``), and makes the
:func:`blueprint` that lays the recording out the active one; every service's stream also
carries it as the default. A service calls :func:`open_recording`
once; it returns ``None`` when dashboards are off, so logging code reads
``if rec is not None: rec.log(...)`` and costs nothing otherwise. Timestamps are
simulation time on the ``sim_time`` timeline (:func:`set_sim_time`).

Every entity path any service logs is built here, so the blueprint and the loggers cannot
drift apart. The tree::

    world/robot, world/demonstrator, world/objects      robot_sim: the simulated truth (world frame)
    world/base                                          robot_sim: T_world_base of the robot base
    world/base/perception/{hand,fingertips,objects,marker_left,marker_right}
    world/base/executor/{planned_hand_path,executed_hand_path,fingertip_targets}
    world/base/learner/{demonstration}/observed/{finger}
    cameras/{left,right}_{wide,foveal}/image (+ hand, fingertips, particles overlays)
    perception/{left,right}_{hough,edges}               perception's foveal Hough space and edge map
    learner/{demonstration}/hand_frame/{observed,estimated}, learner/latent/{name}
    plots/{grip_aperture_mm,servo_error_mm,estimator_residual_m_s2,coupling_force_n,executor_phase}
    logs/{learner,executor}                             text logs of learner and executor events
"""

from __future__ import annotations

import logging

import rerun as rr
import rerun.blueprint as rrb

from services.base import ServiceConfig

APPLICATION_ID = "graspcycle"
SIM_TIMELINE = "sim_time"

log = logging.getLogger("services.dashboard")

# -- entity paths ------------------------------------------------------------------------
WORLD = "world"
ROBOT = "world/robot"
DEMONSTRATOR = "world/demonstrator"
OBJECTS = "world/objects"
BASE = "world/base"
"""The robot base frame (perception, executor and learner log in it) under the world frame."""
EYES = ("left", "right")
CAMERAS = tuple(f"{eye}_{kind}" for kind in ("wide", "foveal") for eye in EYES)
"""The four views: left and right wide (peripheral) and foveal cameras."""
PERCEIVED_HAND = f"{BASE}/perception/hand"
PERCEIVED_FINGERTIPS = f"{BASE}/perception/fingertips"
PERCEIVED_OBJECTS = f"{BASE}/perception/objects"
PLANNED_HAND_PATH = f"{BASE}/executor/planned_hand_path"
EXECUTED_HAND_PATH = f"{BASE}/executor/executed_hand_path"
FINGERTIP_TARGETS = f"{BASE}/executor/fingertip_targets"
OBSERVED_TRACKS = f"{BASE}/learner"
GRIP_APERTURE = "plots/grip_aperture_mm"
SERVO_ERROR = "plots/servo_error_mm"
ESTIMATOR_RESIDUAL = "plots/estimator_residual_m_s2"
"""RMS acceleration residual of the VSG estimate (Ch 6), m/s²."""
COUPLING_FORCE = "plots/coupling_force_n"
EXECUTOR_PHASE = "plots/executor_phase"
LEARNER_LOG = "logs/learner"
EXECUTOR_LOG = "logs/executor"
LATENT = "learner/latent"


def camera(name: str) -> str:
    """The 2-D space of camera view ``name`` (one of :data:`CAMERAS`); overlays live under it."""
    return f"cameras/{name}"


def camera_image(name: str) -> str:
    return f"{camera(name)}/image"


def marker(side: str) -> str:
    return f"{BASE}/perception/marker_{side}"


def hough(eye: str) -> str:
    return f"perception/{eye}_hough"


def edges(eye: str) -> str:
    return f"perception/{eye}_edges"


def observed_track(demonstration: str, finger: int) -> str:
    """A demonstration's fingertip path in the base frame, as the learner cut it."""
    return f"{OBSERVED_TRACKS}/{demonstration}/observed/{finger}"


def hand_frame(demonstration: str, which: str) -> str:
    """``observed`` or ``estimated`` normalised in-hand fingertip paths of a demonstration."""
    return f"learner/{demonstration}/hand_frame/{which}"


def latent(name: str) -> str:
    return f"{LATENT}/{name}"


# -- blueprint ---------------------------------------------------------------------------
BLUEPRINT_ENTITIES: dict[str, tuple[str, ...]] = {
    **{f"camera {name}": (camera_image(name),) for name in CAMERAS},
    "camera overlays": (
        *(f"{camera(f'{eye}_wide')}/hand" for eye in EYES),
        *(f"{camera(f'{eye}_foveal')}/fingertips" for eye in EYES),
    ),
    "scene": (
        ROBOT,
        DEMONSTRATOR,
        OBJECTS,
        BASE,
        PERCEIVED_HAND,
        PERCEIVED_FINGERTIPS,
        PERCEIVED_OBJECTS,
        OBSERVED_TRACKS,
        PLANNED_HAND_PATH,
        EXECUTED_HAND_PATH,
    ),
    "grip aperture": (GRIP_APERTURE,),
    "servoing error": (SERVO_ERROR,),
    "estimator residual": (ESTIMATOR_RESIDUAL,),
    "learner events": (LEARNER_LOG,),
    "executor events": (EXECUTOR_LOG,),
}
"""What each part of the blueprint shows: entity paths that must hold data once a demonstration
was learned and a grasp executed (a path stands for itself and everything under it)."""


def blueprint() -> rrb.Blueprint:
    """The layout of the recording: four camera views with their overlays and the 3-D scene on
    top; grip aperture, servoing error and estimator residual over time, and the learner's and
    executor's event logs below; perception's Hough and edge maps and the learner's hand-frame
    and latent-space plots in a second tab."""
    cameras = rrb.Grid(
        *(rrb.Spatial2DView(origin=camera(name), name=name.replace("_", " ")) for name in CAMERAS),
        grid_columns=2,
        name="cameras",
    )
    scene = rrb.Spatial3DView(origin=WORLD, contents=f"{WORLD}/**", name="scene")
    plots = rrb.Horizontal(
        rrb.TimeSeriesView(origin=GRIP_APERTURE, name="grip aperture (mm)"),
        rrb.TimeSeriesView(origin=SERVO_ERROR, name="servoing error (mm)"),
        rrb.TimeSeriesView(origin=ESTIMATOR_RESIDUAL, name="estimator residual (m/s²)"),
        rrb.TimeSeriesView(origin="plots", contents=[f"+ {COUPLING_FORCE}", f"+ {EXECUTOR_PHASE}"], name="executor"),
    )
    logs = rrb.Horizontal(
        rrb.TextLogView(origin=LEARNER_LOG, name="learner events"),
        rrb.TextLogView(origin=EXECUTOR_LOG, name="executor events"),
    )
    cycle = rrb.Vertical(rrb.Horizontal(cameras, scene), plots, logs, row_shares=[3, 1.2, 1], name="cycle")
    details = rrb.Grid(
        *(rrb.Spatial2DView(origin=hough(eye), name=f"{eye} Hough space") for eye in EYES),
        *(rrb.Spatial2DView(origin=edges(eye), name=f"{eye} edges") for eye in EYES),
        rrb.Spatial3DView(origin="learner", contents=["+ learner/**", f"- {LATENT}/**"], name="hand frame"),
        rrb.Spatial2DView(origin=LATENT, name="latent space"),
        name="details",
    )
    return rrb.Blueprint(rrb.Tabs(cycle, details), collapse_panels=True)


# -- the shared recording ----------------------------------------------------------------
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
    # Every stream carries the blueprint as the application's default, so a viewer fed by services
    # started without `graspcycle up` (docker compose, by hand) lays the recording out the same way.
    if is_grpc_url(target):
        recording.connect_grpc(target, default_blueprint=blueprint())
    else:
        recording.save(target, default_blueprint=blueprint())
    log.info("logging dashboards to %s (recording %s)", target, config.recording_id or "new")
    return recording


def is_grpc_url(target: str) -> bool:
    return target.startswith(("rerun://", "rerun+http://", "rerun+https://", "http://", "https://"))


def send_blueprint(url: str, recording_id: str) -> None:
    """Send :func:`blueprint` into recording ``recording_id`` at the viewer (or proxy) ``url``."""
    recording = rr.RecordingStream(
        APPLICATION_ID, recording_id=recording_id, make_default=False, make_thread_default=False
    )
    recording.connect_grpc(url)
    recording.send_blueprint(blueprint(), make_active=True, make_default=True)
    recording.flush()
    recording.disconnect()


def set_sim_time(recording: rr.RecordingStream, stamp_ns: int) -> None:
    """Put subsequent logs at simulation time ``stamp_ns`` on the shared timeline."""
    recording.set_time(SIM_TIMELINE, duration=stamp_ns * 1e-9)
