"""Executor benchmark: grasps on the simulator with error injection, full vs --no-servo vs --no-coupling.

The trials cover every grasp type annotated on all three sizes of a shape (19 shape–type pairs,
:func:`trial_draw`), in random order, each on the small, medium and large object, each object at
a random pose on the table, so that the goal "a type succeeds on all three sizes" is measured for
every such type (a uniform draw of 50 objects and types tested only 4 types on all sizes). Each
trial runs the grasp three ways on the same reset scene: full (servoing + coupling),
``--no-servo`` and ``--no-coupling``. Errors: encoder offsets σ = 1° and joint/F/T noise in the
simulator; a camera calibration error of 5 mm and 1° (a rigid error about the head, the same for
object and marker, as both are seen by the same cameras) with per-frame noise on the tracks.

Success is the robot's own judgement (tactile + F/T) AND the ground truth (object lifted ≥ 5 cm);
``final_hand_error_mm`` is the true distance between the hand frame and its true grasp pose when
the hand starts closing.

Scope, stated in the JSON: the controller is driven against the zenoh-free simulator core
(``services.executor.simdrive``), with the object and marker tracks emulated from the truth plus
the calibration error, and primitives built from the Table 8.2 reference sets in the library's
payload format (``grasp.reproduce.reference_primitive_payload``).

``--lockstep`` runs the same trials, the full way only so far, over the service stack instead
(:func:`run_lockstep`: robot_sim in lockstep with rendering and error injection, the perception
service, the library and the executor service), written to ``executor_lockstep.json``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import statistics
import time
from collections import Counter, defaultdict
from collections.abc import Sequence
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from bench.common import RESULTS_DIR, write_result  # noqa: E402
from grasp import objects as catalog  # noqa: E402
from grasp.reproduce import reference_primitive_payload, scaled_annotation  # noqa: E402
from services.executor.controller import ExecutorOptions, GraspController, Primitive, RobotModel  # noqa: E402
from services.executor.simdrive import EmulatedCameras, run_grasp  # noqa: E402
from services.robot_sim import scene  # noqa: E402
from services.robot_sim.injection import ErrorLevels  # noqa: E402
from services.robot_sim.simulator import SimConfig, Simulator  # noqa: E402

MODES = {"full": {}, "no_servo": {"servo": False}, "no_coupling": {"coupling": False}}
HEAD_M = np.array([0.0, 0.1, 1.55])
"""About where the cameras are (base frame, m): the calibration rotation turns about it."""


def camera_error(rng: np.random.Generator, translation_m: float = 0.005, rotation_rad: float = np.radians(1.0)) -> np.ndarray:
    axis = rng.normal(size=3)
    R = Rotation.from_rotvec(rotation_rad * axis / np.linalg.norm(axis)).as_matrix()
    direction = rng.normal(size=3)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = HEAD_M - R @ HEAD_M + translation_m * direction / np.linalg.norm(direction)
    return T


KNOCK_M = 0.01
"""An object moved more than this (m) by the time the hand starts closing was knocked by the hand."""


def classify_failure(run: dict) -> str:
    """The failure class of an unsuccessful run, from its phase, reason and the ground truth:
    ``ik_unreachable``, ``perception_lost``, ``knocked_on_approach`` (the object moved before the
    hand closed: a collision, or fingers closing too early), ``no_contact_on_close`` (the close
    ended without the thumb or without an opposing digit touching), ``slipped_on_lift`` (the object
    left the table with the hand but did not stay), ``judged_wrong`` (the robot's own senses and the
    ground truth disagree) or ``other``."""
    if run["success"]:
        return ""
    reason = run["reason"]
    if "out of reach" in reason:
        return "ik_unreachable"
    if "lost" in reason or "does not see" in reason:
        return "perception_lost"
    if run["moved_before_close_mm"] is not None and run["moved_before_close_mm"] > KNOCK_M * 1e3:
        return "knocked_on_approach"
    if run["judged_success"]:
        return "judged_wrong"
    if run["phase"] in ("hold", "lift") and run["max_rise_m"] >= 0.03:
        return "slipped_on_lift"
    if run["phase"] in ("close", "lift", "hold"):
        return "no_contact_on_close"
    return "other"


def trial_draw(rng: np.random.Generator) -> list[tuple[str, str]]:
    """(object id, grasp type) of the trials: every (shape, type) pair whose type is annotated on
    all three sizes of the shape, in random order, each as three consecutive trials on the small,
    medium and large object."""
    by_shape: dict[str, dict[str, str]] = defaultdict(dict)
    for object_id in sorted(catalog.catalog()):
        obj = catalog.get_object(object_id)
        by_shape[obj.shape][obj.size] = object_id
    pairs = []
    for shape, sizes in sorted(by_shape.items()):
        ids = [sizes[size] for size in ("small", "medium", "large") if size in sizes]
        common = set.intersection(*(set(catalog.applicable_grasp_types(i)) for i in ids))
        pairs += [(ids, grasp_type) for grasp_type in sorted(common)]
    order = rng.permutation(len(pairs))
    return [(object_id, pairs[k][1]) for k in order for object_id in pairs[k][0]]


def trial(sim: Simulator, robot: RobotModel, object_id: str, grasp_type: str, pose: np.ndarray,
          mode: str, seed: int) -> dict:
    sim.reset(seed=seed)
    sim.spawn([object_id], pose[None])
    sim.step(20)
    obj = catalog.get_object(object_id)
    reference = catalog.get_object(f"{obj.shape}_medium")
    primitive = Primitive.from_payload(grasp_type, reference_primitive_payload(grasp_type))
    controller = GraspController(robot, primitive, obj, reference, grasp_type, ExecutorOptions(**MODES[mode]))
    rng = np.random.default_rng(seed)
    cameras = EmulatedCameras(camera_error=camera_error(rng), seed=seed)
    start = sim.object_pose(object_id)[:3, 3].copy()
    measured: dict[str, float] = {"max_rise_m": 0.0}

    def on_tick(sim: Simulator, out) -> None:
        position = sim.object_pose(object_id)[:3, 3]
        measured["max_rise_m"] = max(measured["max_rise_m"], float(position[2] - start[2]))
        if out.phase == "close" and "hand_error_mm" not in measured:
            measured["moved_before_close_mm"] = float(np.linalg.norm(position - start) * 1e3)
            annotation = scaled_annotation(reference, grasp_type, controller.scale)
            T_obj = sim.object_pose(object_id)
            yaw_obj = np.eye(4)
            yaw_obj[:3, 3] = T_obj[:3, 3]
            c, s = np.cos(controller.yaw), np.sin(controller.yaw)
            yaw_obj[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
            goal = controller.grasp_hand_pose(yaw_obj @ annotation.hand_pose)[:3, 3]
            hand = sim.data.site_xpos[sim.model.site("right_hand_frame").id]
            measured["hand_error_mm"] = float(np.linalg.norm(hand - goal) * 1e3)
        if out.phase == "lift" and "touching_at_lift" not in measured:
            measured["touching_at_lift"] = sorted({c.split(":")[0] for c in sim.contacts("right")})

    t0, tick0 = time.perf_counter(), sim.tick
    try:
        out = run_grasp(sim, controller, cameras, object_id, max_s=25.0, on_tick=on_tick)
        success, reason, phase = out.success, out.reason, out.phase
    except TimeoutError as exc:
        success, reason, phase = False, str(exc), controller.phase
    wall = time.perf_counter() - t0
    lifted = sim.object_pose(object_id)[2, 3] - start[2]
    run = {"object": object_id, "grasp_type": grasp_type, "mode": mode, "judged_success": bool(success),
           "lifted_m": round(float(lifted), 4), "success": bool(success and lifted >= 0.05), "reason": reason,
           "phase": phase, "hand_error_mm": measured.get("hand_error_mm"),
           "moved_before_close_mm": measured.get("moved_before_close_mm"),
           "max_rise_m": round(measured["max_rise_m"], 4), "touching_at_lift": measured.get("touching_at_lift"),
           "ticks": sim.tick - tick0, "wall_s": round(wall, 2), "loop_hz": (sim.tick - tick0) / wall}
    run["failure"] = classify_failure(run)
    return run


_WORKER: dict = {}


def _trial_modes(spec: tuple) -> list[dict]:
    """One trial (object, type, pose) run the three ways, in a worker process with its own simulator."""
    k, object_id, grasp_type, pose, seed = spec
    if not _WORKER:
        levels = ErrorLevels(encoder_offset_std_rad=np.radians(1.0), joint_noise_std_rad=np.radians(0.05),
                             ft_noise_std=0.05, seed=seed)
        _WORKER["sim"] = Simulator(SimConfig(cameras=(), objects=("cylinder_medium",), errors=levels))
        _WORKER["robot"] = RobotModel("right")
    runs = []
    for mode in MODES:
        result = trial(_WORKER["sim"], _WORKER["robot"], object_id, grasp_type, pose, mode, seed=seed * 1000 + k)
        runs.append(result)
        print(f"trial {k} {object_id} {grasp_type} {mode}: success={result['success']} "
              f"lifted={result['lifted_m']} err={result['hand_error_mm']} {result['failure']} {result['reason']}",
              flush=True)
    return runs


LOCKSTEP_MODES = ("full",)
"""The lockstep run's ways: so far the full one only (every grasp renders and runs perception)."""


def run_lockstep(specs: list[tuple], seed: int, on_run=lambda runs: None) -> list[dict]:
    """The trials over the service stack: robot_sim in lockstep (rendering, error injection on),
    perception, library (the Table 8.2 reference primitives stored over REST) and the executor
    service, started by the demo's launcher; each grasp is a ``GraspRequest`` on
    ``executor/grasp``, its success the result AND the object lifted ≥ 5 cm (``gt/objects``); the
    hand error is the executor's own (visual) estimate when the close starts, for grasps that got there,
    and ``perception_at_close`` what perception saw then against the truth (``gt/objects``,
    ``gt/hand/right``): the object and marker errors and the error of their offset, which is what
    the servo cannot remove; the result's ``detail`` (digits touching and load in the hold, how the
    servoing ended, yaw, scale) and the ``failure`` class of :func:`classify_failure`, from the
    truth as well (how far the object had moved when the close started, its highest rise).
    ``on_run`` is given the runs so far after each grasp."""
    import tempfile
    import uuid

    from graspcycle.demo import DemoConfig, DemoRun, Step, StepFailed
    from proto import (ExecutorStatus, GraspRequest, GraspResult, GtObjects, GtRobotHand, MarkerTrack, ObjectTrack,
                       SimInjectErrors, SimReset, SimSpawn, bus, keys)
    from services.learner.knowledge import HAND_MODEL

    run = DemoRun(DemoConfig(data_dir=Path(tempfile.mkdtemp(prefix="bench-executor-lockstep-")), seed=seed),
                  lambda _line: None)
    truth: dict[str, tuple[int, np.ndarray]] = {}
    """Object id → (stamp, true position) of the latest ``gt/objects``."""

    def true_position(object_id: str, since_ns: int) -> np.ndarray | None:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            stamp, position = truth.get(object_id, (-1, None))
            if stamp >= since_ns:
                return position
            time.sleep(0.05)
        return None

    seen: Counter = Counter()
    """Perception's messages during the current grasp: marker tracks of the right hand seen / lost,
    object tracks with / without the grasped object (why a grasp aborts on lost perception)."""
    current = {"object": "", "seen_ns": -1}
    latest: dict[str, np.ndarray] = {}
    """The latest perceived object centre and marker, and the true marker (base = world frame)."""
    at_close: dict[str, list[float]] = {}
    """Perception against the truth when the executor's close starts: the perceived object and
    marker minus the true ones, and the perceived object−marker offset minus the true one (mm)."""

    def on_marker(m: MarkerTrack, _k: str) -> None:
        if m.side == "right":
            seen["marker_lost" if m.lost else "marker_seen"] += 1
            if not m.lost:
                latest["marker"] = np.asarray(m.position, float)

    def on_objects(m: ObjectTrack, _k: str) -> None:
        if current["object"] in m.labels:
            current["seen_ns"] = m.stamp_ns
            latest["object"] = np.asarray(m.center[m.labels.index(current["object"])], float)
        seen["object_seen" if current["object"] in m.labels else "object_missing"] += 1

    def on_hand(m: GtRobotHand, _k: str) -> None:
        if m.side == "right":
            latest["true_marker"] = np.asarray(m.marker, float)

    moved: dict[str, float] = {}
    """The current object's truth during the grasp: its highest rise (m) and how far it had moved
    when the executor's close started (mm), for :func:`classify_failure`."""

    def on_truth(m: GtObjects, _k: str) -> None:
        truth.update({o: (m.stamp_ns, p[:3, 3].copy()) for o, p in zip(m.object_ids, m.poses)})
        if current["object"] in m.object_ids and "start_z" in moved:
            z = float(m.poses[m.object_ids.index(current["object"])][2, 3])
            moved["max_rise_m"] = max(moved.get("max_rise_m", 0.0), z - moved["start_z"])

    def on_status(m: ExecutorStatus, _k: str) -> None:
        if m.phase == "close" and "moved_before_close_mm" not in moved and "start" in current:
            now = truth.get(current["object"], (-1, None))[1]
            if now is not None:
                moved["moved_before_close_mm"] = round(float(np.linalg.norm(now - current["start"])) * 1e3, 1)
        if m.phase == "close" and not at_close and {"object", "marker", "true_marker"} <= latest.keys():
            true_object = truth.get(current["object"], (-1, None))[1]
            if true_object is None:
                return
            mm = lambda v: [round(float(x) * 1e3, 1) for x in v]  # noqa: E731
            at_close.update({
                "object_error_mm": mm(latest["object"] - true_object),
                "marker_error_mm": mm(latest["marker"] - latest["true_marker"]),
                "offset_error_mm": mm((latest["object"] - latest["marker"]) - (true_object - latest["true_marker"]))})

    def wait_seen(since_ns: int) -> bool:
        """Until perception reports the freshly placed object (as the demo waits before its grasps)."""
        deadline = time.monotonic() + run.config.see_timeout_s
        while time.monotonic() < deadline:
            if current["seen_ns"] >= since_ns:
                return True
            time.sleep(0.05)
        return False

    runs = []
    try:
        run.start(Step("start stack"))
        bus.subscribe(run.session, keys.perception("marker"), MarkerTrack, on_marker)
        bus.subscribe(run.session, keys.perception("objects"), ObjectTrack, on_objects)
        bus.subscribe(run.session, keys.gt("hand/right"), GtRobotHand, on_hand)
        bus.subscribe(run.session, keys.executor_status(), ExecutorStatus, on_status)
        bus.subscribe(run.session, keys.gt("objects"), GtObjects, on_truth)
        for grasp_type in sorted({spec[2] for spec in specs}):
            payload = reference_primitive_payload(grasp_type, HAND_MODEL)
            run.client.create_primitive({"name": f"{grasp_type}-reference", "grasp_type": grasp_type,
                                         "fingers": payload["fingers"], "volar": payload["volar"],
                                         "hand_model": HAND_MODEL}, uuid.uuid4().hex)
            run.client.create_version(f"{grasp_type}-reference",
                                      {"payload": payload, "producer": "bench", "status": "candidate"},
                                      uuid.uuid4().hex)
        for k, object_id, grasp_type, pose, _ in specs:
            for mode in LOCKSTEP_MODES:
                run.sim("reset", SimReset(seed=seed * 1000 + k))
                truth.clear()  # the reset turns the clock back: an earlier grasp's later stamps must not pass as fresh
                run.sim("inject_errors", SimInjectErrors(
                    encoder_offset_std_rad=np.radians(1.0), camera_translation_m=0.005,
                    camera_rotation_rad=np.radians(1.0), image_noise_std=2.0, joint_noise_std_rad=np.radians(0.05),
                    ft_noise_std=0.05, seed=seed * 1000 + k))
                spawned = run.sim("spawn", SimSpawn(object_ids=[object_id], poses=pose[None]))
                start = true_position(object_id, spawned.stamp_ns)
                current["object"] = object_id
                moved.clear()
                current.pop("start", None)
                if start is not None:
                    current["start"] = start
                    moved["start_z"] = float(start[2])
                visible = wait_seen(spawned.stamp_ns)
                seen.clear()
                at_close.clear()
                latest.pop("marker", None)
                latest.pop("object", None)
                t0 = time.perf_counter()
                request = GraspRequest(request_id=uuid.uuid4().hex[:12], object_id=object_id,
                                       primitive=f"{grasp_type}-reference", **MODES[mode])
                try:
                    result = bus.request(run.session, keys.executor_grasp(), request, GraspResult,
                                         timeout_s=run.config.grasp_timeout_s)
                    success, reason, phase, detail = result.success, result.reason, result.phase, result.detail
                    closed = phase in ("close", "lift", "hold")
                    error_mm = result.final_hand_error_m * 1e3 if closed else None
                except (TimeoutError, StepFailed) as exc:
                    success, reason, phase, error_mm, detail = False, str(exc), "", None, {}
                end = true_position(object_id, 0)
                lifted = float(end[2] - start[2]) if start is not None and end is not None else float("nan")
                runs.append({"object": object_id, "grasp_type": grasp_type, "mode": mode,
                             "judged_success": bool(success), "lifted_m": round(lifted, 4),
                             "success": bool(success and lifted >= 0.05), "reason": reason, "phase": phase,
                             "hand_error_mm": error_mm, "wall_s": round(time.perf_counter() - t0, 1),
                             "perception_messages": dict(seen), "seen_before_request": visible,
                             "perception_at_close": dict(at_close), "detail": detail,
                             "moved_before_close_mm": moved.get("moved_before_close_mm"),
                             "max_rise_m": round(moved.get("max_rise_m", 0.0), 4)})
                runs[-1]["failure"] = classify_failure(runs[-1])
                print(f"lockstep trial {k} {object_id} {grasp_type} {mode}: {runs[-1]}", flush=True)
                on_run(runs)
    finally:
        run.stop()
    return runs


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="graspcycle bench executor", description=__doc__)
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--quick", action="store_true", help="a small smoke run for CI")
    parser.add_argument("--lockstep", action="store_true",
                        help="over the service stack (robot_sim lockstep, perception, library, executor), full way only")
    parser.add_argument("--out", type=Path, default=None, help="where to write the JSON")
    parser.add_argument("--only", default="", help="comma-separated trial indices of the draw: rerun only these")
    args = parser.parse_args(argv)
    if args.out is None:
        args.out = RESULTS_DIR / ("executor" + ("_lockstep" if args.lockstep else "")
                                  + ("_quick" if args.quick and args.lockstep else "") + ".json")
    rng = np.random.default_rng(args.seed)
    draw = trial_draw(rng)
    n_trials = int(os.environ.get("GC_BENCH_EXECUTOR_TRIALS", "3" if args.quick else str(len(draw))))
    specs = []
    for k, (object_id, grasp_type) in enumerate(draw[:n_trials]):
        obj = catalog.get_object(object_id)
        pose = np.eye(4)
        pose[:3, 3] = scene.OBJECT_PLACE + [rng.uniform(-0.06, 0.06), rng.uniform(-0.05, 0.05), obj.rest_height]
        specs.append((k, object_id, grasp_type, pose, args.seed))
    if args.only:
        chosen = {int(k) for k in args.only.split(",")}
        specs = [spec for spec in specs if spec[0] in chosen]
        n_trials = len(specs)
    if args.lockstep:
        load_at_start = os.getloadavg()[0]

        def lockstep_figures(runs: list[dict]) -> dict:
            """The figures of the grasps so far (written after each one: a run cut short keeps its
            figures, ``trials_done`` of ``trials``)."""
            successes = [r["success"] for r in runs]
            errors = [r["hand_error_mm"] for r in runs if r["hand_error_mm"] is not None]
            at_close = [r["perception_at_close"] for r in runs if r["perception_at_close"]]

            def norm_median(key: str) -> float | None:
                return round(statistics.median(float(np.linalg.norm(a[key])) for a in at_close), 1) if at_close else None

            return {"trials": n_trials, "trials_done": len(runs),
                    "success": {"full": round(sum(successes) / len(successes), 3)},
                    "failures": {"full": dict(sorted(Counter(r["failure"] for r in runs if r["failure"]).items()))},
                    "final_hand_error_mm_median": {"full": round(statistics.median(errors), 2) if errors else None},
                    "perception_at_close_mm_median": {
                        "object_error": norm_median("object_error_mm"), "marker_error": norm_median("marker_error_mm"),
                        "offset_error": norm_median("offset_error_mm"), "grasps": len(at_close),
                        "definition": ("when the executor's close starts: the length of the perceived object centre "
                                       "minus the true one, of the perceived wrist marker minus the true one, and of "
                                       "the perceived object−marker offset minus the true offset (what the servo "
                                       "cannot see), median over the grasps that got there")},
                    "mode": ("lockstep: robot_sim (lockstep, rendering, error injection) → perception → executor "
                             "service, primitives from the library"),
                    "load_average_at_start": round(load_at_start, 1), "load_average_now": round(os.getloadavg()[0], 1),
                    "runs": runs}

        runs = run_lockstep(specs, args.seed,
                            on_run=lambda runs: write_result(args, "executor", lockstep_figures(runs)))
        figures = lockstep_figures(runs)
        path = write_result(args, "executor", figures)
        print(f"wrote {path}: { {k: v for k, v in figures.items() if k != 'runs'} }")
        return 0
    workers = max(1, int(os.environ.get("GC_BENCH_EXECUTOR_WORKERS", "2")))
    load_at_start = os.getloadavg()[0]
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        runs = [run for trial_runs in pool.imap(_trial_modes, specs) for run in trial_runs]

    def rate(mode: str) -> float | None:
        chosen = [r["success"] for r in runs if r["mode"] == mode]
        return round(sum(chosen) / len(chosen), 3) if chosen else None

    def median_error(mode: str) -> float | None:
        errors = [r["hand_error_mm"] for r in runs if r["mode"] == mode and r["hand_error_mm"] is not None]
        return round(statistics.median(errors), 2) if errors else None

    per_type: dict[str, dict[str, list[bool]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        if r["mode"] == "full":
            per_type[r["grasp_type"]][catalog.get_object(r["object"]).size].append(r["success"])
    figures = {
        "trials": n_trials,
        "success": {m: rate(m) for m in MODES},
        "final_hand_error_mm_median": {m: median_error(m) for m in MODES},
        "per_type_success": {t: {size: round(sum(v) / len(v), 3) for size, v in sizes.items()}
                             for t, sizes in sorted(per_type.items())},
        "types_succeeding_on_all_sizes": sorted(
            t for t, sizes in per_type.items() if len(sizes) == 3 and all(all(v) for v in sizes.values())),
        "loop_hz": round(sum(r["ticks"] for r in runs) / sum(r["wall_s"] for r in runs), 1),
        "loop_hz_definition": ("control ticks per wall-clock second of one process over all runs, each tick = "
                               "one controller tick (perception bookkeeping, DMP+VSG RK4 step, arm IK, finger IK) "
                               "plus one 10 ms simulator step (5 physics steps at 500 Hz); plan ticks included; "
                               f"{workers} worker processes on 2 shared cores, load average at start "
                               f"{load_at_start:.1f}"),
        "command_rate_hz_sim": 100.0,
        "command_rate_definition": "joint commands per simulated second: one per 10 ms control tick, every tick",
        "failures": {m: dict(sorted(Counter(r["failure"] for r in runs if r["mode"] == m and r["failure"]).items()))
                     for m in MODES},
        "library": "table-8.2-reference-sets",
        "mode": ("emulated tracks: the controller driven against the simulator core (services.executor.simdrive), "
                 "object and marker tracks made from the ground truth moved by one rigid camera error about the "
                 "head; not the lockstep service stack with the perception service"),
        "errors": {"encoder_offset_deg": 1.0, "camera_translation_mm": 5.0, "camera_rotation_deg": 1.0,
                   "track_noise_mm": 0.5, "ft_noise_n": 0.05},
        "runs": runs,
    }
    path = write_result(args, "executor", figures)
    print(f"wrote {path}: { {k: v for k, v in figures.items() if k != 'runs'} }")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
