"""The learner's Rerun logs (DESIGN §6) into the shared recording (paths from :mod:`services.dashboard`).

* ``logs/learner``: every LearnerEvent as a text log line.
* ``world/base/learner/{demo}/observed/{finger}``: the demonstration's fingertip paths in the
  base frame, preshape (Tstart–Tpre) and enclose (Tpre–Tend) as separate strips.
* ``learner/{demo}/hand_frame/observed`` and ``…/estimated``: the normalised in-hand fingertip
  paths the VSG was fitted to, and the paths the learned VSG reproduces (``grasp.integrate``).
* ``plots/estimator_residual_m_s2``: the RMS acceleration residual of the VSG estimation (Ch 6).
* ``learner/latent/{primitive}`` and ``learner/latent/{demo}``: the demonstration's latent
  trajectory (2-D PCA, §7.4.1) among the stored demonstrations of each known primitive.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from grasp.demo import Demonstration
from grasp.learn import LearnedPrimitive, reproduce_fingertips
from proto import LearnerEvent
from services import dashboard as paths
from services.dashboard import set_sim_time

FINGER_COLOURS = np.array([[0, 200, 0], [120, 200, 255], [0, 0, 200], [230, 120, 200], [220, 0, 0]], np.uint8)
"""Thumb green, index light blue, middle dark blue, ring pink, pinkie red (thesis Fig. 8.2)."""


def log_event(rec: rr.RecordingStream, event: LearnerEvent) -> None:
    level = rr.TextLogLevel.ERROR if event.kind == "failed" else rr.TextLogLevel.INFO
    text = f"{event.kind} {event.demonstration_id} {event.primitive}"
    if event.version:
        text += f" v{event.version}"
    if event.reason:
        text += f": {event.reason}"
    set_sim_time(rec, event.stamp_ns)
    rec.log(paths.LEARNER_LOG, rr.TextLog(text, level=level))


def log_learning(rec: rr.RecordingStream, demo_id: str, demo: Demonstration, learned: LearnedPrimitive,
                 latent: tuple[np.ndarray, dict[str, np.ndarray]] | None) -> None:
    seg = learned.segmentation
    tips = demo.fingertips
    for i, colour in enumerate(FINGER_COLOURS):
        pre = tips[seg.start:seg.pre + 1, i]
        enclose = tips[seg.pre:seg.end + 1, i]
        strips = [s[np.isfinite(s).all(axis=1)] for s in (pre, enclose)]
        rec.log(paths.observed_track(demo_id, i),
                rr.LineStrips3D(strips, colors=[colour, colour // 2], radii=[0.001, 0.0015]))
    residual = learned.diagnostics.get("estimation", {}).get("residual_rms")
    if residual is not None:
        rec.log(paths.ESTIMATOR_RESIDUAL, rr.Scalars(float(residual)))
    observed = learned.fingertips_reference
    if observed is not None:
        rec.log(paths.hand_frame(demo_id, "observed"),
                rr.LineStrips3D([observed[:, i] for i in range(5)], colors=FINGER_COLOURS, radii=0.0008))
        estimated = reproduce_fingertips(learned)
        rec.log(paths.hand_frame(demo_id, "estimated"),
                rr.LineStrips3D([estimated[:, i] for i in range(5)], colors=FINGER_COLOURS // 2 + 100, radii=0.0012))
    if latent is not None:  # the first two latent dimensions (the plane of the thesis's latent space)
        own, known = latent
        for name, points in known.items():
            rec.log(paths.latent(name), rr.Points2D(points[:, :2], radii=0.02))
        rec.log(paths.latent(demo_id), rr.Points2D(own[:, :2], radii=0.04, colors=[255, 200, 0]))
