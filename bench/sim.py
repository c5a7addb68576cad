"""Simulator benchmark: real-time factor, render time per camera and physics time per step.

``rtf`` is simulated seconds per wall second of the robot_sim loop in ``fast`` mode with the
service's full load: physics at 500 Hz, control and sensors at 100 Hz, all four 640×480 cameras at
25 Hz with image noise, ground truth, the demonstrator running (a new demonstration starts
whenever one ends) and every message encoded as it would be published (msgpack; the zenoh put
itself is left out). Goal: ``rtf`` ≥ 1.0 on 2 cores with software EGL rendering.
``render_ms_per_camera`` times one noise-free render (scene update, draw, read-back);
``physics_us_per_step`` one ``mj_step`` of the whole scene. ``rtf_idle_wide_only`` is the loop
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

from bench.common import median_time, parse_args, write_result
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

    runs = [real_time_factor(sim, sim_seconds, counter) for _ in range(repeats)]
    rtf, rtf_cpu = [r[0] for r in runs], [r[1] for r in runs]
    render_ms = {
        name: 1e3 * median_time(lambda name=name: sim.render(name, noise=False), repeats=repeats, inner=10)
        for name in sim.config.cameras
    }
    render_cpu_ms = 1e3 * median_cpu_time(lambda: sim.render("left_wide", noise=False), repeats, inner=10)
    image = sim.render("left_wide", noise=False)
    noise_ms = 1e3 * median_time(lambda: sim.errors.noisy_image(image), repeats=repeats, inner=10)
    physics_s = median_time(lambda: mujoco.mj_step(sim.model, sim.data), repeats=repeats, inner=200)
    physics_cpu_s = median_cpu_time(lambda: mujoco.mj_step(sim.model, sim.data), repeats, inner=200)
    camera_set_ms = 1e3 * median_time(sim.camera_set, repeats=repeats, inner=3)
    sim.close()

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
        "render_ms_per_camera": round(statistics.median(render_ms.values()), 2),
        "render_ms_by_camera": {k: round(v, 2) for k, v in render_ms.items()},
        "render_cpu_ms_per_camera": round(render_cpu_ms, 2),
        "image_noise_ms_per_camera": round(noise_ms, 3),
        "camera_set_ms": round(camera_set_ms, 2),
        "physics_us_per_step": round(physics_s * 1e6, 1),
        "physics_cpu_us_per_step": round(physics_cpu_s * 1e6, 1),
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
