"""Drive a :class:`GraspController` against the zenoh-free simulator core (tests, benchmarks).

The robot's senses are read from the simulator: encoders (with the simulator's injected
offsets and noise), tactile and wrist F/T. The object and marker tracks a camera would give are
made from the true object pose and marker site, moved by one fixed calibration error (a rigid
``camera_error`` and a ``camera_bias``; both are seen by the same cameras, so a calibration error
moves both alike), with small per-frame noise, at the camera rate. The full service path uses the perception service instead.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from proto import MarkerTrack, ObjectTrack
from services.executor.controller import GraspController, Observation, TickOutput
from services.robot_sim import model as robot_model


@dataclass
class EmulatedCameras:
    """Object and marker tracks from the simulator's truth plus a shared calibration bias (m)."""

    camera_bias: np.ndarray = field(default_factory=lambda: np.zeros(3))
    camera_error: np.ndarray = field(default_factory=lambda: np.eye(4))
    """A rigid calibration error (4×4, base frame) applied to every perceived point before the bias."""
    noise_m: float = 0.0005
    size_noise_m: float = 0.002
    seed: int = 0
    lose_object_after_s: float | None = None
    object_back_after_s: float | None = None
    """With ``lose_object_after_s``: the object is seen again from this simulated time on (an occlusion)."""
    lose_marker_after_s: float | None = None

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self.camera_bias = np.asarray(self.camera_bias, float)
        self.camera_error = np.asarray(self.camera_error, float)

    def _seen(self, point: np.ndarray) -> np.ndarray:
        T = self.camera_error
        return T[:3, :3] @ point + T[:3, 3] + self.camera_bias + self.rng.normal(0, self.noise_m, 3)

    def objects(self, sim, object_id: str) -> ObjectTrack:
        back = self.object_back_after_s is not None and sim.time_s >= self.object_back_after_s
        if self.lose_object_after_s is not None and sim.time_s >= self.lose_object_after_s and not back:
            return ObjectTrack(stamp_ns=sim.stamp_ns, frame="base")
        obj = sim.catalog[object_id]
        pose = sim.object_pose(object_id)
        extent = 2 * np.abs(pose[:3, :3]) @ obj.bounding_half_extents
        centre = self._seen(pose[:3, 3])
        size = extent + self.rng.normal(0, self.size_noise_m, 3)
        return ObjectTrack(stamp_ns=sim.stamp_ns, frame="base", labels=[object_id], shapes=[obj.shape],
                           center=centre[None], size=size[None], confidence=np.ones(1))

    def marker(self, sim, side: str = "right") -> MarkerTrack:
        if self.lose_marker_after_s is not None and sim.time_s >= self.lose_marker_after_s:
            return MarkerTrack(stamp_ns=sim.stamp_ns, frame="base", side=side, lost=True)
        site = sim.model.site(robot_model.MARKER_SITES[side]).id
        position = self._seen(sim.data.site_xpos[site])
        return MarkerTrack(stamp_ns=sim.stamp_ns, frame="base", side=side, position=position, confidence=1.0,
                           lost=False)


def run_grasp(sim, controller: GraspController, cameras: EmulatedCameras, object_id: str,
              max_s: float = 30.0, on_tick=None, control_every: int = 1, touch_dropout=None) -> TickOutput:
    """Tick ``controller`` against ``sim`` until it is done; returns the last output. The
    controller ticks on every ``control_every``-th 10 ms step (1: 100 Hz; more: an executor
    behind the simulator, which skips to the newest joint state), its command held in between.
    ``touch_dropout(sim, controller)``, when given, is a tactile fault: the ticks it is true for
    read zero on every touch sensor."""
    side = controller.robot.side
    objects = marker = None
    out = None
    for step in range(int(max_s * sim.config.control_hz)):
        if sim.camera_due() or objects is None:
            objects, marker = cameras.objects(sim, object_id), cameras.marker(sim, side)
        if step % control_every:
            sim.step()
            continue
        tactile = next(t for t in sim.tactile() if t.side == side)
        if touch_dropout is not None and touch_dropout(sim, controller):
            tactile = replace(tactile, force=np.zeros_like(tactile.force))
        wrench = next(w for w in sim.wrenches() if w.side == side)
        obs = Observation(stamp_ns=sim.stamp_ns, joints=sim.joint_state(), objects=objects, marker=marker,
                          tactile=tactile, wrench=wrench)
        out = controller.tick(obs)
        if on_tick is not None:
            on_tick(sim, out)
        if out.command is not None:
            sim.command(out.command)
        if out.done:
            return out
        sim.step()
    raise TimeoutError(f"the grasp did not finish within {max_s} s of simulated time (phase {out.phase})")
