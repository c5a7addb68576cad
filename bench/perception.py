"""Perception benchmark: trackers against robot_sim ground truth, in lockstep (issue 7).

Each sequence resets the simulator, places an object, starts a motion of the demonstrator
hand (a grasp demonstration, or a pure translation, rotation or opening/closing of the
hand) and then, camera set by camera set, renders the four cameras, runs
:class:`services.perception.pipeline.Perception` on them, applies its gaze command and
compares the tracks with the ground truth of that very set (lockstep by construction: the
simulator waits for perception). Fingertip pixel errors are taken in the foveal views for
the fingertips the simulator reports visible; 3-D errors in the base frame.
``closing_involved_tracked_frac``: over the camera sets of a grasp demonstration's closing (Tpre to
Tend, the demonstrator's ``enclose`` phase), of the grasp's involved fingertips both foveal views
see (ray-cast ground truth), the fraction perception publishes not lost and within
:data:`CLOSING_TRACKED_MM` of the truth (what the learner receives of the closing);
``closing_involved_mm_mean`` the 3-D error of those it publishes not lost.

Run: ``python -m bench.perception --seed 0 [--quick] [--jobs N] [--every K] [--speed S]`` → ``bench/results/perception.json``
(``--jobs N`` runs the sequences in N processes, each with its own simulator; the pipeline rate is
timed afterwards, alone; ``--every K`` runs every K-th sequence only, all motion kinds and a third
of the grasp types for K = 3, for a machine too loaded for the full set; ``--speed S`` the
demonstrator's pace for the grasp demonstrations, 1.0 the natural speed).
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from bench.common import median_time, parse_args, write_result  # noqa: E402
from grasp.humanhand import HumanHand  # noqa: E402
from grasp.objects import GRASP_TYPES  # noqa: E402
from proto import JointCommand  # noqa: E402
from services.perception.gaze import GAZE_JOINTS, GazeController  # noqa: E402
from services.perception.objects import priors_from_catalog  # noqa: E402
from services.perception.pipeline import Perception, PerceptionConfig  # noqa: E402
from services.robot_sim.demonstrator import build_playback  # noqa: E402
from services.robot_sim.model import base_pose  # noqa: E402
from services.robot_sim.simulator import SimConfig, Simulator  # noqa: E402

CLOSING_TRACKED_MM = 15.0
"""During a demonstration's closing (Tpre to Tend) an involved fingertip both foveal views see counts
as received by the learner when perception publishes it not lost and within this distance (3-D) of
its true position (``closing_involved_tracked_frac``)."""

WRONG_TRACK_PX = 30.0
"""A visible fingertip tracked farther than this (px) from its true pixel is on something else
(a knuckle, a neighbour finger); ``fingertip_wrong_tracked_frac`` counts those not marked lost."""

OBJECTS = ("cylinder_medium", "sphere_small", "box_large", "disc_medium", "sphere_large", "cylinder_small")


@dataclass(frozen=True)
class Trial:
    """One benchmark sequence: motion kind, grasp type (for grasps), object, hand size, seed."""

    kind: str
    grasp_type: str
    object_id: str
    hand_scale: float
    seed: int
    speed: float = 1.0
    """The demonstrator's pace (grasps only; ``SimDemonstrate.speed``)."""


def sequences(quick: bool, seed: int, catalog, speed: float = 1.0) -> list[Trial]:
    rng = np.random.default_rng(seed)
    out = []
    if quick:
        return [Trial("grasp", "tripod", "cylinder_medium", 1.0, seed, speed),
                Trial("translation", "tripod", "cylinder_medium", 1.0, seed + 1)]
    for i, grasp_type in enumerate(GRASP_TYPES):
        usable = [o for o in OBJECTS if grasp_type in catalog[o].grasps] or [o for o in catalog if grasp_type in catalog[o].grasps]
        for k in range(2):
            obj = usable[(i + k) % len(usable)]
            out.append(Trial("grasp", grasp_type, obj, float(rng.choice([0.9, 1.0, 1.1])), seed + 100 * i + k, speed))
    for kind in ("translation", "rotation", "open_close"):
        for k in range(6):
            out.append(Trial(kind, "tripod", "cylinder_medium", float(rng.choice([0.9, 1.0, 1.1])), seed + 1000 + 10 * k))
    return out


def scripted_motion(sim: Simulator, seq: Trial):
    """The thesis's test motions (§8.2, Fig 8.3) of the open hand held across the table, facing the
    robot: a translation, a rotation (yaw), or closing and opening the fingers."""
    from dataclasses import replace

    from scipy.spatial.transform import Rotation

    from grasp.synth import PhaseTimes, generate_demonstration
    from services.robot_sim import scene

    obj = sim.catalog[seq.object_id]
    start = scene.demonstrator_start_pose()
    base = generate_demonstration(seq.grasp_type, obj, sim.object_pose(seq.object_id), start,
                                  hand_scale=seq.hand_scale, seed=seq.seed, rate_hz=sim.config.control_hz)
    hand = HumanHand(seq.hand_scale)
    rng = np.random.default_rng(seq.seed)
    n = int(3.0 * sim.config.control_hz)
    t = np.arange(n) / sim.config.control_hz
    a = 0.5 - 0.5 * np.cos(2 * np.pi * t / t[-1])  # 0 → 1 → 0, smooth
    pose0 = start.copy()
    pose0[:3, 3] += np.array([0.0, -0.22, -0.02]) + rng.uniform(-0.03, 0.03, 3)
    open_hand = hand.open_posture()
    closed = base.finger_joints[int(np.searchsorted(base.t, base.phases.t_end))]
    poses = np.repeat(pose0[None], n, axis=0)
    joints = np.repeat(open_hand[None], n, axis=0)
    if seq.kind == "translation":
        poses[:, :3, 3] += a[:, None] * np.array([0.10, -0.05, 0.05]) * rng.choice([-1, 1], 3)
    elif seq.kind == "rotation":
        for i in range(n):
            poses[i, :3, :3] = Rotation.from_rotvec([0.0, 0.0, 0.5 * a[i]]).as_matrix() @ pose0[:3, :3]
    elif seq.kind == "open_close":
        joints = open_hand[None] + a[:, None] * (closed - open_hand)[None]
    tips_hand = hand.fingertips(joints)
    tips_world = np.einsum("nij,nkj->nki", poses[:, :3, :3], tips_hand) + poses[:, None, :3, 3]
    end = float(t[-1]) + 10.0
    phases = PhaseTimes(**{name: (0.0 if name == "t_start" else end) for name in PhaseTimes.__dataclass_fields__})
    return replace(base, t=t, hand_pose=poses, finger_joints=joints, fingertips_world=tips_world,
                   fingertips_hand=tips_hand, markers=np.zeros((n, 8, 3)),
                   object_pose=np.repeat(sim.object_pose(seq.object_id)[None], n, axis=0), phases=phases)


class Run:
    """Error samples of one benchmark run, by motion kind."""

    def __init__(self):
        self.samples = defaultdict(lambda: defaultdict(list))
        self.sequences = defaultdict(list)

    def add(self, kind: str, name: str, values) -> None:
        self.samples[kind][name].extend(np.atleast_1d(np.asarray(values, float)).tolist())


def run_sequence(sim: Simulator, seq: Trial, run: Run, priors, warmup_sets: int = 8, verbose: bool = False) -> None:
    sim.reset(seed=seq.seed)
    sim.spawn([seq.object_id], sim.default_object_pose(seq.object_id)[None])
    perception = Perception(priors, PerceptionConfig(handedness="right"), seed=seq.seed)
    gaze = GazeController()
    state = sim.joint_state()
    gaze.reset(dict(zip(state.names, state.position)))
    involved = np.zeros(5, bool)  # the fingers the demonstrated grasp closes (none for the scripted motions)
    if seq.kind == "grasp":
        detail = sim.demonstrate(seq.grasp_type, seq.object_id, speed=seq.speed, hand_scale=seq.hand_scale, seed=seq.seed)
        duration = detail["duration_s"]
        involved = np.asarray(sim.playback.motion.involved, bool)
    else:
        motion = scripted_motion(sim, seq)
        sim.hand.set_scale(sim.model, seq.hand_scale)
        sim.playback = build_playback(motion, sim.time_s, sim.tick_ns * 1e-9)
        duration = float(motion.t[-1])
    T_base_world = np.linalg.inv(base_pose(sim.data))
    n_sets = int(duration * sim.config.camera_hz)
    reinitialised = restarted = 0
    tracked = False
    started: set[str] = set()
    closing = [0, 0]  # involved fingertip-sets of the closing seen by both views, and of them received
    for k in range(n_sets):
        while not sim.camera_due():
            sim.step()
        frames = {f"{f.eye}_{f.kind}": f for f in sim.camera_set()}
        truth = {f"{g.eye}_{g.kind}": g for g in sim.image_points()}
        gt = sim.gt_demonstrator()
        result = perception.process(frames)
        for eye, view in result.views.items():
            # a view's first initialisation is not a re-initialisation
            reinitialised += int(view.reinitialised and eye in started)
            restarted += int(view.restarted and eye in started)
            if view.initialised:
                started.add(eye)
        tracked = len(started) == 2
        if result.gaze_target is not None:
            dt = 1.0 / sim.config.camera_hz
            cams = {e: (frames[f"{e}_foveal"].K, frames[f"{e}_foveal"].T_base_cam) for e in ("left", "right")}
            targets = gaze.update(result.gaze_target, cams, dt)
            sim.command(JointCommand(stamp_ns=sim.stamp_ns, source="perception", names=list(GAZE_JOINTS),
                                     position=np.array([targets[n] for n in GAZE_JOINTS])))
        sim.step()
        if k < warmup_sets or not gt.active:
            continue
        # fingertips, 2-D per foveal view (visible ones) and 3-D
        tips_gt = (T_base_world[:3, :3] @ gt.fingertips.T).T + T_base_world[:3, 3]
        for i, eye in enumerate(("left", "right")):
            view = result.views[eye]
            g = truth[f"{eye}_foveal"]
            if eye in started:  # a view that dropped its track has lost the fingertips it sees
                lost = view.lost | (not view.initialised)
                ok = g.fingertips_visible & ~lost
                run.add(seq.kind, "fingertip_px", np.linalg.norm(view.uv[ok] - g.fingertips_uv[ok], axis=1))
                run.add(seq.kind, "fingertip_lost_frac", (g.fingertips_visible & lost)[g.fingertips_visible])
                off = np.linalg.norm(view.uv - g.fingertips_uv, axis=1) > WRONG_TRACK_PX
                run.add(seq.kind, "fingertip_wrong_tracked_frac", (off & ~lost)[g.fingertips_visible])
        both = truth["left_foveal"].fingertips_visible & truth["right_foveal"].fingertips_visible & ~result.fingertips.lost
        run.add(seq.kind, "fingertip_mm", 1000 * np.linalg.norm(result.fingertips.position[both] - tips_gt[both], axis=1))
        if gt.phase == "enclose":  # Tpre to Tend: the closing the learner needs
            seen = truth["left_foveal"].fingertips_visible & truth["right_foveal"].fingertips_visible & involved
            error_mm = 1000 * np.linalg.norm(result.fingertips.position - tips_gt, axis=1)
            published = seen & ~result.fingertips.lost
            received = (published & (error_mm <= CLOSING_TRACKED_MM))[seen]
            run.add(seq.kind, "closing_involved_tracked", received)
            closing = [closing[0] + int(seen.sum()), closing[1] + int(received.sum())]
            run.add(seq.kind, "closing_involved_mm", error_mm[published])
        hand_gt = T_base_world[:3, :3] @ gt.hand_pose[:3, 3] + T_base_world[:3, 3]
        if not result.hand.lost:
            run.add(seq.kind, "hand_mm", 1000 * np.linalg.norm(result.hand.position - hand_gt))
        if result.objects is not None:
            for label, centre in zip(result.objects.labels, result.objects.center):
                if label == seq.object_id and gt.phase in ("rest", "reach"):
                    obj_gt = T_base_world[:3, :3] @ sim.object_pose(label)[:3, 3] + T_base_world[:3, 3]
                    run.add(seq.kind, "object_mm", 1000 * np.linalg.norm(centre - obj_gt))
        if verbose:
            print(k, gt.phase, "hand", None if result.hand.lost else round(1000 * np.linalg.norm(result.hand.position - hand_gt)),
                  "vis", truth["left_foveal"].fingertips_visible.astype(int), "lost", result.views["left"].lost.astype(int),
                  "err", np.round(np.linalg.norm(result.views["left"].uv - truth["left_foveal"].fingertips_uv, axis=1)))
    run.sequences[seq.kind].append(dict(grasp_type=seq.grasp_type, object_id=seq.object_id, hand_scale=seq.hand_scale,
                                        initialised=tracked, reinitialisations=reinitialised,
                                        whole_hand_reinitialisations=restarted,
                                        closing_involved_visible=closing[0], closing_involved_tracked=closing[1]))


def raise_right_hand(sim: Simulator, rng: np.random.Generator | None = None) -> None:
    """Bring the robot's right hand over the table into the wide views (out sideways, up, in)."""
    def go(names, q, ticks):
        sim.command(JointCommand(stamp_ns=sim.stamp_ns, source="bench", names=names, position=np.array(q, float)))
        sim.step(ticks)

    go(["Shoulder_2_R"], [0.8], 100)
    go(["Shoulder_1_R"], [-1.3], 100)
    go(["Shoulder_2_R"], [0.2], 100)
    jitter = np.zeros(3) if rng is None else rng.uniform([-0.05, 0.0, 0.0], [0.05, 0.2, 0.2])
    go(["Shoulder_1_R", "Elbow_R", "Upperarm_R"], np.array([-0.5, 0.0, 0.7]) + jitter, 150)


def marker_sequence(sim: Simulator, run: Run, priors, seed: int, sets: int = 12) -> None:
    """The robot raises its right hand into view at a few poses; the marker is triangulated."""
    perception = Perception(priors, seed=seed)
    rng = np.random.default_rng(seed)
    for k in range(sets):
        sim.reset(seed=seed + k)
        raise_right_hand(sim, rng)
        while not sim.camera_due():
            sim.step()
        frames = {f"{f.eye}_{f.kind}": f for f in sim.camera_set()}
        result = perception.process(frames)
        T_base_world = np.linalg.inv(base_pose(sim.data))
        truth = {h.side: h for h in sim.gt_robot_hands()}
        for m in result.markers:
            gt = T_base_world[:3, :3] @ truth[m.side].marker + T_base_world[:3, 3]
            run.add("marker", "marker_mm", 1000 * np.linalg.norm(m.position - gt))


def stereo_rate(sim: Simulator, priors, seed: int) -> tuple[float, float]:
    """Camera sets per second of the fingertip pipeline (both foveal views, triangulation) while
    the hand is tracked: sets of a thesis translation sequence recorded with active gaze, timed
    once both views track; by wall time (median over repeats) and by the process's CPU time (what
    one core of its own gives, whatever else runs on the machine)."""
    trial = Trial("translation", "tripod", "cylinder_medium", 1.0, seed)
    sim.reset(seed=seed)
    sim.spawn([trial.object_id], sim.default_object_pose(trial.object_id)[None])
    motion = scripted_motion(sim, trial)
    sim.playback = build_playback(motion, sim.time_s, sim.tick_ns * 1e-9)
    perception = Perception(priors, seed=seed)
    gaze = GazeController()
    state = sim.joint_state()
    gaze.reset(dict(zip(state.names, state.position)))
    tracked_sets = []
    for _ in range(int(float(motion.t[-1]) * sim.config.camera_hz)):
        while not sim.camera_due():
            sim.step()
        frames = {f"{f.eye}_{f.kind}": f for f in sim.camera_set()}
        result = perception.process(frames)
        if result.gaze_target is not None:
            cams = {e: (frames[f"{e}_foveal"].K, frames[f"{e}_foveal"].T_base_cam) for e in ("left", "right")}
            targets = gaze.update(result.gaze_target, cams, 1.0 / sim.config.camera_hz)
            sim.command(JointCommand(stamp_ns=sim.stamp_ns, source="perception", names=list(GAZE_JOINTS),
                                     position=np.array([targets[n] for n in GAZE_JOINTS])))
        if all(v.initialised for v in result.views.values()):
            tracked_sets.append({k: v for k, v in frames.items() if k.endswith("_foveal")})
        sim.step()
    if len(tracked_sets) < 5:
        raise RuntimeError("the fingertips were not tracked long enough to time the pipeline")
    timing = Perception(priors, seed=seed)
    for frames in tracked_sets[:3]:
        timing.fingertip_step(frames)
    it = iter(tracked_sets[3:] * 20)
    per_set = median_time(lambda: timing.fingertip_step(next(it)), repeats=30)
    cpu_start = time.process_time()
    for _ in range(30):
        timing.fingertip_step(next(it))
    return 1.0 / per_set, 30 / max(time.process_time() - cpu_start, 1e-9)


def summarise(values: list[float]) -> dict:
    if not values:
        return {"mean": None, "p95": None, "n": 0}
    v = np.asarray(values)
    return {"mean": round(float(v.mean()), 2), "p95": round(float(np.percentile(v, 95)), 2), "n": int(len(v))}


def run_sequences(seqs: list[Trial]) -> tuple[dict, dict]:
    """Run ``seqs`` on a simulator of this process; the error samples and per-sequence records as plain dicts."""
    sim = Simulator(SimConfig(objects=("cylinder_medium",), errors=_camera_noise()))
    priors = priors_from_catalog()
    run = Run()
    try:
        for seq in seqs:
            run_sequence(sim, seq, run, priors)
            print(f"[{os.getpid()}] {seq.kind} {seq.grasp_type} {seq.object_id} ×{seq.hand_scale}", flush=True)
    finally:
        sim.close()
    return {k: dict(v) for k, v in run.samples.items()}, dict(run.sequences)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    options = {"--jobs": 1, "--every": 1, "--speed": 1.0}
    for flag in options:
        if flag in argv:
            at = argv.index(flag)
            options[flag] = type(options[flag])(argv[at + 1])
            del argv[at:at + 2]
    jobs, every, speed = max(1, options["--jobs"]), max(1, options["--every"]), options["--speed"]
    args = parse_args("perception", argv, __doc__.splitlines()[0])
    sim = Simulator(SimConfig(objects=("cylinder_medium",), errors=_camera_noise()))
    priors = priors_from_catalog()
    run = Run()
    seqs = sequences(args.quick, args.seed, sim.catalog, speed)[::every]
    started = time.perf_counter()
    chunks = [seqs[i::jobs] for i in range(jobs)]
    if jobs == 1:
        results = [run_sequences(seqs)]
    else:
        with multiprocessing.get_context("spawn").Pool(jobs) as pool:
            results = pool.map(run_sequences, chunks)
    for samples, per_sequence in results:
        for kind, named in samples.items():
            for name, values in named.items():
                run.add(kind, name, values)
        for kind, records in per_sequence.items():
            run.sequences[kind].extend(records)
    marker_sequence(sim, run, priors, args.seed, sets=4 if args.quick else 12)
    rate, rate_cpu = stereo_rate(sim, priors, args.seed)
    all_kinds = [k for k in run.samples if k != "marker"]
    pooled = defaultdict(list)
    for kind in all_kinds:
        for name, values in run.samples[kind].items():
            pooled[name].extend(values)
    seq_list = [s for kind in run.sequences.values() for s in kind]
    clean = [s for s in seq_list if s["initialised"] and s["reinitialisations"] == 0]
    figures = {
        "sequences": len(seq_list),
        "fingertip_px_mean": summarise(pooled["fingertip_px"])["mean"],
        "fingertip_px_p95": summarise(pooled["fingertip_px"])["p95"],
        "fingertip_mm_mean": summarise(pooled["fingertip_mm"])["mean"],
        "hand_mm_mean": summarise(pooled["hand_mm"])["mean"],
        "object_mm_mean": summarise(pooled["object_mm"])["mean"],
        "marker_mm_mean": summarise(run.samples["marker"]["marker_mm"])["mean"],
        "tracked_without_reinit_frac": round(len(clean) / max(len(seq_list), 1), 3),
        "tracked_without_whole_hand_reinit_frac": round(
            sum(s["initialised"] and s["whole_hand_reinitialisations"] == 0 for s in seq_list) / max(len(seq_list), 1), 3),
        "stereo_hz": round(rate, 1),
        "stereo_hz_cpu": round(rate_cpu, 1),
        "fingertip_lost_frac": summarise(pooled["fingertip_lost_frac"])["mean"],
        "fingertip_wrong_tracked_frac": summarise(pooled["fingertip_wrong_tracked_frac"])["mean"],
        "closing_involved_tracked_frac": summarise(pooled["closing_involved_tracked"])["mean"],
        "closing_involved_mm_mean": summarise(pooled["closing_involved_mm"])["mean"],
        "by_motion": {kind: {name: summarise(v) for name, v in run.samples[kind].items()} for kind in all_kinds},
        "goals": {"fingertip_px_mean": 3, "fingertip_px_p95": 8, "fingertip_mm_mean": 5, "hand_mm_mean": 10,
                  "object_mm_mean": 5, "marker_mm_mean": 3, "tracked_without_reinit_frac": 0.95, "stereo_hz": 25},
        "per_sequence": {kind: runs for kind, runs in run.sequences.items()},
        "wall_s": round(time.perf_counter() - started, 1),
        "jobs": jobs,
        "every": every,
        "demonstration_speed": speed,
        "load_average": [round(v, 2) for v in os.getloadavg()],
    }
    path = write_result(args, "perception", figures)
    print(path)
    for key in ("fingertip_px_mean", "fingertip_px_p95", "fingertip_mm_mean", "hand_mm_mean", "object_mm_mean",
                "marker_mm_mean", "tracked_without_reinit_frac", "stereo_hz"):
        print(f"{key:30s} {figures[key]}  (goal {figures['goals'][key]})")
    for key in ("fingertip_lost_frac", "fingertip_wrong_tracked_frac", "closing_involved_tracked_frac", "closing_involved_mm_mean"):
        print(f"{key:30s} {figures[key]}")
    sim.close()
    return 0


def _camera_noise():
    from services.robot_sim.injection import ErrorLevels

    return ErrorLevels(image_noise_std=2.0)


if __name__ == "__main__":
    raise SystemExit(main())
