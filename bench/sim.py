"""Simulator benchmark: real-time factor, render time per camera and physics time per step.

``rtf`` is simulated seconds per wall second of the robot_sim loop in ``fast`` mode with the
service's full load: physics at 500 Hz, control and sensors at 100 Hz, all four 640×480 cameras at
25 Hz with image noise, ground truth, the demonstrator running (a new demonstration starts
whenever one ends) and every message encoded as it would be published (msgpack; the zenoh put
itself is left out). Goal: ``rtf`` ≥ 1.0 on 2 cores with software EGL rendering.
``render_ms_per_camera`` times one noise-free render drawn anew (scene update, draw, read-back);
``camera_set_ms`` is one camera set of the still scene (so with its images reused);
``images_reused_frac`` is the share of the rtf runs' images whose view had not changed, so the
last image was used again (:meth:`Simulator.render`);
``physics_us_per_step`` one ``mj_step`` of the whole scene. ``fingertip_visible_frac``: the
demonstrator's fingertips seen (ray-cast ground truth) in both foveal views with the gaze on the
hand, from the demonstration's start to Tend, mean over the twelve grasp types
(:func:`fingertip_visibility`; goal ≥ 0.8), ``fingertip_closing_involved_visible_frac`` the same
for the involved fingertips from Tpre to Tend (``demo_fingertip_visibility``: the same figures for
the two grasps ``graspcycle demo`` demonstrates), ``open_hand_all_visible_frac`` the worst type's
fraction of open-hand sets with all five seen in both views (goal 1). ``rtf_idle_wide_only`` is the loop
with no demonstration and ``--foveal demonstrating`` (two wide cameras rendered), the load of an
executor-only run. All figures are medians over repeats.
The machines are shared, so CPU-time figures (``rtf_cpu``: simulated seconds per CPU second used
by this process, renderer threads included; ``render_cpu_ms_per_camera``,
``physics_cpu_us_per_step``) and the load average are reported next to the wall-clock ones.
"""

from __future__ import annotations

import os
import statistics
import threading
import time
from collections.abc import Sequence

import services.robot_sim  # noqa: F401  (EGL before mujoco)

import mujoco
import numpy as np

from bench.common import median_time, parse_args, write_result
from graspcycle.demo import FIRST, SECOND
from grasp.objects import GRASP_TYPES
from grasp.synth import OPEN_HOLD_S
from services.robot_sim.injection import ErrorLevels
from services.robot_sim.runner import SimLoop
from services.robot_sim.simulator import SimConfig, Simulator

DEMONSTRATIONS = ("heavy_power_wrap", "tripod", "prismatic_wrap", "pinch")


def _keep_demonstrating(sim: Simulator, counter: list[int]) -> None:
    if sim.playback is None:
        grasp_type = DEMONSTRATIONS[counter[0] % len(DEMONSTRATIONS)]
        sim.demonstrate(grasp_type, "cylinder_medium", seed=counter[0])
        counter[0] += 1


def real_time_factor(sim: Simulator, sim_seconds: float, counter: list[int] | None) -> tuple[float, float]:
    """Simulated seconds per wall second and per CPU second of this process (all its threads,
    the renderer's included) of the fast loop over ``sim_seconds`` of simulation."""
    encoded = [0]

    def publish(_channel, message) -> None:
        encoded[0] += len(message.encode())

    loop = SimLoop(sim, publish, "fast")
    ticks = int(round(sim_seconds * sim.config.control_hz))
    stop = threading.Event()
    start_wall, start_cpu, start_sim = time.perf_counter(), time.process_time(), sim.time_s
    for _ in range(ticks):
        if counter is not None:
            _keep_demonstrating(sim, counter)
        loop.run(stop, max_ticks=1)
    simulated = sim.time_s - start_sim
    return simulated / (time.perf_counter() - start_wall), simulated / (time.process_time() - start_cpu)


def _object_for(sim: Simulator, grasp_type: str) -> str:
    """The catalog object a grasp type is demonstrated on: the first medium one, else large, else small."""
    for size in ("medium", "large", "small"):
        for object_id, obj in sim.catalog.items():
            if obj.size == size and grasp_type in obj.grasps:
                return object_id
    raise ValueError(f"no catalog object is annotated for {grasp_type}")


def fingertip_visibility(sim: Simulator, grasp_type: str, seed: int, open_from_s: float = 0.4,
                         object_id: str | None = None) -> dict:
    """Ground-truth fingertip visibility in the foveal views over one demonstration, from its start
    to Tend, with the gaze kept on the hand (``gaze_command`` on the fingertips' mean at every camera
    set, as the perception's gaze does): ``visible_frac`` the fraction of fingertip-frames seen (5
    tips × 2 foveal cameras × sets), ``reach_visible_frac`` the same from Tstart on,
    ``closing_involved_visible_frac`` that of the grasp's involved fingertips from Tpre to Tend (the
    closing the learner needs to see), and ``open_all_visible_frac`` the fraction of sets of the open-hand phase (from ``open_from_s``,
    once the gaze has arrived, to OPEN_HOLD_S) in which all five are seen in both views. The object
    is ``object_id``, else :func:`_object_for` the type."""
    sim.reset()
    object_id = object_id or _object_for(sim, grasp_type)
    sim.spawn([object_id], sim.default_object_pose(object_id)[None])
    sim.demonstrate(grasp_type, object_id, seed=seed)
    phases, involved = sim.playback.motion.phases, sim.playback.motion.involved
    seen, times = [], []
    while sim.time_s < phases.t_end:
        if sim.camera_due():
            sim.command(sim.gaze_command(sim.gt_demonstrator().fingertips.mean(axis=0)))
            seen.append([p.fingertips_visible for p in sim.image_points() if p.kind == "foveal"])
            times.append(sim.time_s)
        sim.step()
    seen, times = np.array(seen, bool), np.array(times)
    open_phase = seen[(times >= open_from_s) & (times < OPEN_HOLD_S)]
    return {"object_id": object_id, "visible_frac": float(seen.mean()),
            "reach_visible_frac": float(seen[times >= phases.t_start].mean()),
            "closing_involved_visible_frac": float(seen[times >= phases.t_pre][:, :, involved].mean()),
            "open_all_visible_frac": float(open_phase.all(axis=(1, 2)).mean())}


def median_cpu_time(fn, repeats: int, inner: int) -> float:
    """Median over ``repeats`` of the CPU time (s, all threads of this process) of one of ``inner`` calls."""
    times = []
    for _ in range(repeats):
        start = time.process_time()
        for _ in range(inner):
            fn()
        times.append((time.process_time() - start) / inner)
    return statistics.median(times)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args("sim", argv, __doc__.splitlines()[0])
    repeats = 1 if args.quick else 5
    sim_seconds = 0.4 if args.quick else 4.0
    sim = Simulator(SimConfig(errors=ErrorLevels(seed=args.seed)))
    counter = [args.seed]
    _keep_demonstrating(sim, counter)
    sim.step(40)  # the hand is in view
    sim.camera_set()  # create the renderer outside the timings

    before = dict(sim.render_stats)
    runs = [real_time_factor(sim, sim_seconds, counter) for _ in range(repeats)]
    rtf, rtf_cpu = [r[0] for r in runs], [r[1] for r in runs]
    reused = sim.render_stats["reused"] - before["reused"]
    images = reused + sim.render_stats["drawn"] - before["drawn"]
    render_ms = {
        name: 1e3 * median_time(lambda name=name: sim.render(name, noise=False, reuse=False), repeats=repeats,
                                inner=10)
        for name in sim.config.cameras
    }
    render_cpu_ms = 1e3 * median_cpu_time(lambda: sim.render("left_wide", noise=False, reuse=False), repeats,
                                          inner=10)
    image = sim.render("left_wide", noise=False)
    noise_ms = 1e3 * median_time(lambda: sim.errors.noisy_image(image), repeats=repeats, inner=10)
    physics_s = median_time(lambda: mujoco.mj_step(sim.model, sim.data), repeats=repeats, inner=200)
    physics_cpu_s = median_cpu_time(lambda: mujoco.mj_step(sim.model, sim.data), repeats, inner=200)
    camera_set_ms = 1e3 * median_time(sim.camera_set, repeats=repeats, inner=3)
    sim.close()

    viewer = Simulator(SimConfig())
    visibility = {g: fingertip_visibility(viewer, g, args.seed) for g in GRASP_TYPES}
    demo_visibility = {f"{g} on {o}": fingertip_visibility(viewer, g, args.seed, object_id=o) for g, o in (FIRST, SECOND)}
    viewer.close()

    idle = Simulator(SimConfig(foveal="demonstrating", errors=ErrorLevels(seed=args.seed)))
    idle.camera_set()  # create the renderer outside the timings
    idle_runs = [real_time_factor(idle, sim_seconds, None) for _ in range(repeats)]
    idle.close()

    figures = {
        "rtf": round(statistics.median(rtf), 3),
        "rtf_runs": [round(r, 3) for r in rtf],
        "rtf_goal": 1.0,
        "rtf_cpu": round(statistics.median(rtf_cpu), 3),
        "load_average_1min": round(os.getloadavg()[0], 2),
        "rtf_idle_wide_only": round(statistics.median(r[0] for r in idle_runs), 3),
        "rtf_cpu_idle_wide_only": round(statistics.median(r[1] for r in idle_runs), 3),
        "images_reused_frac": round(reused / max(images, 1), 3),
        "render_ms_per_camera": round(statistics.median(render_ms.values()), 2),
        "render_ms_by_camera": {k: round(v, 2) for k, v in render_ms.items()},
        "render_cpu_ms_per_camera": round(render_cpu_ms, 2),
        "image_noise_ms_per_camera": round(noise_ms, 3),
        "camera_set_ms": round(camera_set_ms, 2),
        "physics_us_per_step": round(physics_s * 1e6, 1),
        "physics_cpu_us_per_step": round(physics_cpu_s * 1e6, 1),
        "fingertip_visible_frac": round(statistics.mean(v["visible_frac"] for v in visibility.values()), 3),
        "fingertip_visible_frac_goal": 0.8,
        "fingertip_reach_visible_frac": round(statistics.mean(v["reach_visible_frac"] for v in visibility.values()), 3),
        "fingertip_closing_involved_visible_frac": round(
            statistics.mean(v["closing_involved_visible_frac"] for v in visibility.values()), 3),
        "open_hand_all_visible_frac": round(min(v["open_all_visible_frac"] for v in visibility.values()), 3),
        "demo_fingertip_visibility": {k: {n: (round(x, 3) if isinstance(x, float) else x) for n, x in v.items()}
                                      for k, v in demo_visibility.items()},
        "fingertip_visibility_by_type": {g: {k: (round(x, 3) if isinstance(x, float) else x) for k, x in v.items()}
                                         for g, v in visibility.items()},
        "config": {"physics_hz": sim.config.physics_hz, "control_hz": sim.config.control_hz,
                   "camera_hz": sim.config.camera_hz, "cameras": list(sim.config.cameras),
                   "image": [sim.config.width, sim.config.height], "sim_seconds_per_run": sim_seconds},
    }
    path = write_result(args, "sim", figures)
    print(f"rtf {figures['rtf']} (goal ≥ 1.0), render {figures['render_ms_per_camera']} ms/camera, "
          f"physics {figures['physics_us_per_step']} µs/step → {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
