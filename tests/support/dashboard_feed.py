"""A service that drives every service's dashboard code on real data, for the blueprint test.

Run (by ``graspcycle up --services tests.support.dashboard_feed``) as ``python -m
tests.support.dashboard_feed``: it opens the shared recording like any service and logs
through the real dashboard functions of robot_sim (the scene of a real simulator), the
executor (a real grasp of the medium cylinder on that simulator), perception (a rendered
stereo set through the real pipeline) and the learner (two learned synthetic demonstrations),
prints ``dashboard feed done`` once everything is flushed, and waits to be stopped.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from proto import GraspResult
from services.base import Service, main
from services.dashboard import open_recording

DONE = "dashboard feed done"


def feed_robot_and_executor(recording, service: Service) -> None:
    from grasp import objects as catalog
    from grasp.reproduce import reference_primitive_payload
    from services.executor import dashboard as executor_dashboard
    from services.executor.controller import ExecutorOptions, GraspController, Primitive, RobotModel
    from services.executor.simdrive import EmulatedCameras, run_grasp
    from services.robot_sim.dashboard import SceneLogger
    from services.robot_sim.simulator import SimConfig, Simulator

    grasp, target = "medium_precision_wrap", "cylinder_medium"
    sim = Simulator(SimConfig(cameras=(), objects=(target,)))
    try:
        scene = SceneLogger(recording, sim)
        model = catalog.get_object(target)
        controller = GraspController(RobotModel("right"), Primitive.from_payload(grasp, reference_primitive_payload(grasp)),
                                     model, model, grasp, ExecutorOptions())
        ticks = [0]

        def on_tick(sim, out) -> None:
            ticks[0] += 1
            if ticks[0] % 4 == 0:  # the simulator's camera rate
                scene.log(sim.stamp_ns, ticks[0] // 4)
            executor_dashboard.log_tick(recording, sim.stamp_ns, controller, out)

        out = run_grasp(sim, controller, EmulatedCameras(camera_bias=[0.005, -0.004, 0.003], seed=1), target,
                        on_tick=on_tick)
        result = GraspResult(stamp_ns=sim.stamp_ns, request_id="feed", success=out.success, phase=out.phase,
                             reason=out.reason, final_hand_error_m=out.hand_error_m)
        executor_dashboard.log_result(recording, sim.stamp_ns, result)
        service.log.info("grasp logged (%s)", "success" if result.success else result.reason)
    finally:
        sim.close()


def feed_perception(recording) -> None:
    """The robot's four cameras on the table (objects found), then the rendered test hand (fingertips)."""
    from services.perception.dashboard import log_set
    from services.perception.objects import priors_from_catalog
    from services.perception.pipeline import Perception
    from services.robot_sim.simulator import SimConfig, Simulator
    from tests.test_perception_robustness import stereo_set
    from tests.test_perception_scenes import HandScene

    sim = Simulator(SimConfig(objects=("cylinder_medium",)))
    try:
        table = {f"{f.eye}_{f.kind}": f for f in sim.camera_set()}
    finally:
        sim.close()
    perception = Perception(priors_from_catalog())
    log_set(recording, 20_000_000, table, perception.process(table), perception)
    scene = HandScene()
    try:
        views = scene.render()
    finally:
        scene.close()
    perception = Perception(priors=[])
    frames = stereo_set(views, 40_000_000)
    log_set(recording, 40_000_000, frames, perception.process(frames), perception)


def feed_learner(recording) -> None:
    from services.learner.core import Learner
    from services.learner.detect import DemonstrationDetector, Ended
    from services.learner.knowledge import Knowledge
    from services.learner.outbox import Outbox
    from tests.learner_fixtures import feed, grasp_demo, track_stream

    with tempfile.TemporaryDirectory() as tmp:
        learner = Learner(Knowledge(), Outbox(Path(tmp) / "outbox.db"), lambda _event: None, recording=recording)
        detector = DemonstrationDetector()
        for seed in range(2):
            stream = track_stream(grasp_demo(rate_hz=25, noise_m=0.002, seed=seed), t0_ns=seed * 10**10)
            ended = next(e for e in feed(detector, stream) if isinstance(e, Ended))
            learner.learn(ended.demonstration, ended.demonstration_id, label={"grasp_type": "tripod"})


def run(service: Service) -> None:
    recording = open_recording(service.config)
    if recording is None:
        raise SystemExit("dashboard_feed needs dashboards on (GC_RERUN)")
    np.random.seed(0)
    feed_learner(recording)
    feed_perception(recording)
    feed_robot_and_executor(recording, service)
    recording.flush()
    print(DONE, flush=True)
    service.stopping.wait()
    recording.disconnect()


if __name__ == "__main__":
    raise SystemExit(main("dashboard_feed", run))
