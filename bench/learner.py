"""Benchmark of online one-shot learning: ``python -m bench.learner --seed N [--quick]``.

24 unlabelled demonstrations (two of each Table 8.2 type, random objects, object positions,
hand sizes and pace) into an empty library, then 24 more. The learner service runs for real
(its ``run`` on a zenoh session through a real router, the real library server, the durable
outbox); demonstrations reach it as perception's track messages, one frame after the other,
and the next demonstration starts once the previous one is stored (or failed).

``source`` says where the tracks came from. ``synth-tracks`` (default): HandTrack /
FingertipTrack / ObjectTrack built from the human motion generator (``grasp.synth``, stereo
sampling: 25 Hz, 4 mm noise), the object track following the object as the hand lifts it.
``lockstep`` (``--lockstep``): robot_sim in lockstep and perception as child processes, each
demonstration a SimDemonstrate on a spawned catalog object, the learner seeing only
perception's tracks.

Keys: ``latency_s_p50`` / ``latency_s_max`` (end of a demonstration, as the learner detects
it, to its version stored in the library, wall clock); ``created`` and ``updated`` counts per
round; ``classification_accuracy``: the share of second-round demonstrations that updated
the primitive created (in the first round) from a demonstration of their own grasp type;
``reproduction_mm_mean``: the stored primitive's VSG replayed (``grasp.integrate``) from the
demonstration's start configuration, against the demonstration's noise-free ground truth
(same hand frame, Eq 5.24, and same segment), mean fingertip distance over the involved
fingers on the subject's hand scale.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np

from bench.common import write_result
from bench.demos import synthetic_demo
from grasp.handframe import fingertips_in_hand_frame, hand_frame_from_fingertips
from grasp.integrate import integrate_grasp
from grasp.normalize import hand_length_ratio, to_reference_hand
from grasp.taxonomy import TABLE_8_2_TYPES
from grasp.vsg import VSGParameters
from proto import FingertipTrack, HandTrack, LearnerEvent, ObjectTrack, bus, keys

RESULTS = Path(__file__).resolve().parent / "results" / "learner.json"
STEREO_RATE_HZ = 25.0
STEREO_NOISE_M = 0.004
REST_BEFORE_S = 1.0
"""The demonstrator holds still this long before each demonstration."""


def stereo_stream(sample, t0_ns: int, rng: np.random.Generator) -> tuple[list, np.ndarray, np.ndarray]:
    """Perception's messages for one synthetic demonstration (rest first), and the noise-free
    hand and fingertip positions at the same stamps (ground truth for the reproduction)."""
    motion = sample.motion
    t = np.arange(-REST_BEFORE_S, motion.t[-1], 1.0 / STEREO_RATE_HZ)
    clipped = np.clip(t, 0.0, motion.t[-1])

    def at(values: np.ndarray) -> np.ndarray:
        flat = values.reshape(len(motion.t), -1)
        out = np.stack([np.interp(clipped, motion.t, flat[:, k]) for k in range(flat.shape[1])], axis=1)
        return out.reshape((len(t),) + values.shape[1:])

    hand_gt, tips_gt = at(motion.hand_position), at(motion.fingertips_world)
    objects = at(motion.object_pose[:, :3, 3])
    hand = hand_gt + rng.normal(0.0, STEREO_NOISE_M, hand_gt.shape)
    tips = tips_gt + rng.normal(0.0, STEREO_NOISE_M, tips_gt.shape)
    messages = []
    for k in range(len(t)):
        stamp = t0_ns + int(round((t[k] - t[0]) * 1e9))
        messages.append(ObjectTrack(stamp_ns=stamp, frame="base", labels=[motion.object_id],
                                    shapes=[motion.object_id.split("_")[0]], center=objects[k][None],
                                    size=np.full((1, 3), 0.06), confidence=np.ones(1)))
        messages.append(FingertipTrack(stamp_ns=stamp, frame="base", position=tips[k], confidence=np.ones(5),
                                       lost=np.zeros(5, bool)))
        messages.append(HandTrack(stamp_ns=stamp, frame="base", position=hand[k], confidence=1.0, lost=False))
    return messages, hand_gt, tips_gt


def reproduction_mm(vsg_dict: dict, segmentation: dict, hand_gt: np.ndarray, tips_gt: np.ndarray,
                    hand_length_m: float) -> float:
    """The stored VSG replayed from the true start configuration vs the true in-hand fingertips;
    ``hand_gt`` (T, 3) and ``tips_gt`` (T, 5, 3) at the frames of the learner's window."""
    a, b = segmentation["start"], segmentation["end"] + 1
    R = hand_frame_from_fingertips(tips_gt[a:b], hand_gt[a:b])
    G = to_reference_hand(fingertips_in_hand_frame(tips_gt[a:b], hand_gt[a:b], R), hand_length_m)
    vsg = VSGParameters.from_dict(vsg_dict)
    traj = integrate_grasp(vsg, G[0], duration=vsg.t_end, dt=0.005)
    frames = np.linspace(0.0, vsg.t_end, len(G))
    flat = traj.fingertips.reshape(len(traj.times), 15)
    rep = np.stack([np.interp(frames, traj.times, flat[:, j]) for j in range(15)], axis=1).reshape(len(G), 5, 3)
    dev = np.linalg.norm(rep - G, axis=2)[:, vsg.fingers_involved]
    return float(1000.0 * dev.mean() * hand_length_ratio(hand_length_m))


def run(seed: int, quick: bool) -> dict:
    from grasp.learn import warm_up as learn_warm_up
    from services.base import Service, parse_config
    from services.learner.__main__ import add_arguments
    from services.learner.__main__ import run as run_learner
    from services.library.client import LibraryClient
    from services.library.testing import LibraryServer
    from tests.support.net import free_endpoint

    types = TABLE_8_2_TYPES[:1] if quick else TABLE_8_2_TYPES
    per_type = 1 if quick else 2
    rng = np.random.default_rng(seed)
    endpoint = free_endpoint()
    tmp = Path(tempfile.mkdtemp(prefix="bench-learner-"))
    router = bus.Router([endpoint]).start()
    session = bus.open_session([endpoint])
    events: list[LearnerEvent] = []
    bus.subscribe(session, keys.learner_events(), LearnerEvent, lambda m, k: events.append(m))
    publishers = {n: bus.Publisher(session, keys.perception(n)) for n in ("hand", "fingertips", "objects")}
    library = LibraryServer(tmp / "library")
    library.start()
    service = Service(parse_config("learner", ["--router", endpoint, "--data-dir", str(tmp / "learner"),
                                               "--library-url", library.url, "--library-token", library.token],
                                   add_arguments))
    # as the service's own main does before it is ready (services.base.main's warm-ups): the latency
    # measured is the learning's, not numba's first compilation (minutes in a fresh checkout, where
    # the first demonstrations timed out)
    warm_up_s = learn_warm_up()
    print(f"learning warmed up in {warm_up_s:.1f} s", flush=True)
    thread = threading.Thread(target=run_learner, args=(service,), daemon=True)
    thread.start()
    client = LibraryClient(library.url, library.token)
    rows = []
    t0_ns = 0
    demo_seed = seed * 1000
    try:
        time.sleep(2.0)  # the service declares its subscriptions and rebuilds from the library
        for round_ in (1, 2):
            order = [gt for gt in types for _ in range(per_type)]
            rng.shuffle(order)
            for gt in order:
                demo_seed += 1
                sample = synthetic_demo(gt, seed=demo_seed, mode="stereo")
                messages, hand_gt, tips_gt = stereo_stream(sample, t0_ns, rng)
                seen = len(events)
                for m in messages:
                    publishers[{"HandTrack": "hand", "FingertipTrack": "fingertips", "ObjectTrack": "objects"}[m.TYPE]].put(m)
                    if m.TYPE == "HandTrack":
                        time.sleep(0.001)
                t0_ns = messages[-1].stamp_ns + 1_000_000_000
                row = {"round": round_, "grasp_type": gt, "seed": demo_seed, "object": sample.motion.object_id,
                       "hand_scale": round(sample.motion.hand_scale, 3)}
                done = _wait(events, seen, timeout_s=90.0)
                if done is None or done.kind == "failed":
                    row.update(status="failed", reason=done.reason if done else "timeout")
                    rows.append(row)
                    print(json.dumps(row), flush=True)
                    continue
                version = client.version(done.primitive, done.version)
                demo_record = client.demonstration(version["demonstrations"][0])["data"]
                offset = int(round((demo_record["t0_ns"] - messages[0].stamp_ns) / 1e9 * STEREO_RATE_HZ))
                n = len(demo_record["demonstration"]["t"])
                row.update(status=done.kind.removeprefix("primitive_"), primitive=done.primitive,
                           version=done.version, latency_s=float(done.detail["latency_s"]),
                           reproduction_mm=reproduction_mm(version["payload"]["vsg"], demo_record["segmentation"],
                                                           hand_gt[offset:offset + n], tips_gt[offset:offset + n],
                                                           sample.motion.hand_length))
                rows.append(row)
                print(json.dumps(row), flush=True)
    finally:
        service.stopping.set()
        thread.join(timeout=30)
        service.close()
        client.close()
        library.stop()
        session.close()
        router.stop()
    return summarise(rows) | {"warm_up_s": round(warm_up_s, 1)}


def run_lockstep(seed: int, quick: bool) -> dict:
    """The same protocol with robot_sim (lockstep, rendering) and perception as child processes:
    each demonstration is a SimDemonstrate on a spawned catalog object; the learner sees only
    perception's tracks; the reproduction is measured against ``gt/demonstrator``."""
    import os
    import subprocess
    import sys

    from grasp import objects
    from grasp.learn import warm_up as learn_warm_up
    from proto import GtDemonstrator, SimDemonstrate, SimReply, SimReset, SimSpawn
    from services.base import Service, parse_config
    from services.learner.__main__ import add_arguments
    from services.learner.__main__ import run as run_learner
    from services.library.client import LibraryClient
    from services.library.testing import LibraryServer
    from services.robot_sim import scene
    from tests.support.net import free_endpoint

    types = TABLE_8_2_TYPES[:1] if quick else TABLE_8_2_TYPES
    per_type = 1 if quick else 2
    rng = np.random.default_rng(seed)
    plan = []
    for round_ in (1, 2):
        order = [gt for gt in types for _ in range(per_type)]
        rng.shuffle(order)
        for gt in order:
            candidates = sorted(o.object_id for o in objects.catalog().values() if gt in o.grasp_types)
            plan.append((round_, gt, candidates[int(rng.integers(len(candidates)))], float(rng.uniform(0.9, 1.1))))
    endpoint = free_endpoint()
    tmp = Path(tempfile.mkdtemp(prefix="bench-learner-lockstep-"))
    router = bus.Router([endpoint]).start()
    session = bus.open_session([endpoint])
    events: list[LearnerEvent] = []
    truth: list[tuple[int, np.ndarray, np.ndarray]] = []
    bus.subscribe(session, keys.learner_events(), LearnerEvent, lambda m, k: events.append(m))
    bus.subscribe(session, keys.gt("demonstrator"), GtDemonstrator,
                  lambda m, k: truth.append((m.stamp_ns, m.hand_pose[:3, 3].copy(), m.fingertips.copy())))
    env = dict(os.environ, MUJOCO_GL="egl")
    ids = sorted({p[2] for p in plan})
    children = [subprocess.Popen([sys.executable, "-m", "services.robot_sim", "--router", endpoint, "--mode", "lockstep",
                                  "--lockstep-participants", "perception", "--objects", ",".join(ids),
                                  "--seed", str(seed)], env=env),
                subprocess.Popen([sys.executable, "-m", "services.perception", "--router", endpoint], env=env)]
    library = LibraryServer(tmp / "library")
    library.start()
    service = Service(parse_config("learner", ["--router", endpoint, "--data-dir", str(tmp / "learner"),
                                               "--library-url", library.url, "--library-token", library.token],
                                   add_arguments))
    # as the service's own main does before it is ready (services.base.main's warm-ups): the latency
    # measured is the learning's, not numba's first compilation (minutes in a fresh checkout, where
    # the first demonstrations timed out)
    warm_up_s = learn_warm_up()
    print(f"learning warmed up in {warm_up_s:.1f} s", flush=True)
    thread = threading.Thread(target=run_learner, args=(service,), daemon=True)
    thread.start()
    client = LibraryClient(library.url, library.token)
    rows = []
    try:
        bus.wait_alive(session, keys.alive_all(), ["robot_sim", "perception", "learner"], timeout_s=120)
        bus.request(session, keys.sim("reset"), SimReset(seed=seed), SimReply, timeout_s=60)
        for n, (round_, gt, object_id, hand_scale) in enumerate(plan):
            obj = objects.get_object(object_id)
            pose = objects.pose_matrix(scene.OBJECT_PLACE + [0.0, 0.0, obj.rest_height], np.array([1.0, 0, 0, 0]))
            bus.request(session, keys.sim("spawn"), SimSpawn(object_ids=[object_id], poses=pose[None]), SimReply,
                        timeout_s=60)
            seen = len(events)
            reply = bus.request(session, keys.sim("demonstrate"),
                                SimDemonstrate(grasp_type=gt, object_id=object_id, hand_scale=hand_scale,
                                               seed=seed * 1000 + n), SimReply, timeout_s=60)
            row = {"round": round_, "grasp_type": gt, "object": object_id, "hand_scale": round(hand_scale, 3)}
            if not reply.ok:
                rows.append(row | {"status": "failed", "reason": f"robot_sim: {reply.error}"})
                continue
            done = _wait(events, seen, timeout_s=900.0)
            if done is None or done.kind == "failed":
                rows.append(row | {"status": "failed", "reason": done.reason if done else "timeout"})
                print(json.dumps(rows[-1]), flush=True)
            else:
                version = client.version(done.primitive, done.version)
                record = client.demonstration(version["demonstrations"][0])["data"]
                stamps = record["t0_ns"] + np.round(np.asarray(record["demonstration"]["t"]) * 1e9)
                ts = np.array([t for t, _, _ in truth], float)
                hand_gt = np.stack([np.interp(stamps, ts, [h[k] for _, h, _ in truth]) for k in range(3)], axis=1)
                tips = np.stack([f for _, _, f in truth]).reshape(len(truth), 15)
                tips_gt = np.stack([np.interp(stamps, ts, tips[:, k]) for k in range(15)], axis=1).reshape(-1, 5, 3)
                rows.append(row | {"status": done.kind.removeprefix("primitive_"), "primitive": done.primitive,
                                   "version": done.version, "latency_s": float(done.detail["latency_s"]),
                                   "reproduction_mm": reproduction_mm(version["payload"]["vsg"], record["segmentation"],
                                                                      hand_gt, tips_gt, 0.19 * hand_scale)})
                print(json.dumps(rows[-1]), flush=True)
            deadline = time.monotonic() + 900
            while time.monotonic() < deadline:  # the demonstrator finishes (lift, place, return)
                state = bus.request(session, keys.sim("state"), SimReset(), SimReply, timeout_s=60)
                if not state.detail.get("demonstration"):
                    break
                time.sleep(1.0)
    finally:
        service.stopping.set()
        thread.join(timeout=30)
        service.close()
        client.close()
        library.stop()
        for child in children:
            child.terminate()
            child.wait(30)
        session.close()
        router.stop()
    result = summarise(rows)
    result.update(source="lockstep", lockstep="robot_sim (lockstep) → perception → learner", warm_up_s=round(warm_up_s, 1))
    return result


def _wait(events: list[LearnerEvent], seen: int, timeout_s: float) -> LearnerEvent | None:
    """The outcome (primitive_created/updated, or failed) of the first demonstration that
    ended since event ``seen``; a detection failure if none ended; None on timeout."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        new = events[seen:]
        ended = next((e.demonstration_id for e in new if e.kind == "demonstration_ended"), None)
        for e in new:
            if ended is not None and e.demonstration_id == ended and e.kind in (
                    "primitive_created", "primitive_updated", "failed"):
                return e
        if ended is None and time.monotonic() > deadline - timeout_s + 20.0:
            failed = [e for e in new if e.kind == "failed"]
            if failed:
                return failed[0]
        time.sleep(0.02)
    return None


def summarise(rows: list[dict]) -> dict:
    stored = [r for r in rows if r["status"] in ("created", "updated")]
    latencies = [r["latency_s"] for r in stored]
    creator = {r["primitive"]: r["grasp_type"] for r in rows if r["round"] == 1 and r["status"] == "created"}
    second = [r for r in rows if r["round"] == 2]
    correct = [r for r in second if r["status"] == "updated" and creator.get(r["primitive"]) == r["grasp_type"]]
    counts = {f"round{k}": Counter(r["status"] for r in rows if r["round"] == k) for k in (1, 2)}
    return {
        "source": "synth-tracks",
        "lockstep": "pending: needs robot_sim and perception (tracks here come from grasp.synth)",
        "demonstrations": len(rows),
        "latency_s_p50": statistics.median(latencies) if latencies else None,
        "latency_s_max": max(latencies) if latencies else None,
        "created": sum(1 for r in stored if r["status"] == "created"),
        "updated": sum(1 for r in stored if r["status"] == "updated"),
        "failed": sum(1 for r in rows if r["status"] == "failed"),
        "per_round": {k: dict(v) for k, v in counts.items()},
        "classification_accuracy": len(correct) / len(second) if second else None,
        "reproduction_mm_mean": float(np.mean([r["reproduction_mm"] for r in stored])) if stored else None,
        "goals": {"latency_s_p50": 1.0, "latency_s_max": 3.0, "classification_accuracy": 0.9,
                  "reproduction_mm_mean": 10.0},
        "load_average": [round(v, 2) for v in os.getloadavg()],
        "rows": rows,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.learner", description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="one type, one demonstration per round")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--lockstep", action="store_true",
                        help="tracks from robot_sim (lockstep) and perception instead of grasp.synth")
    args = parser.parse_args(argv)
    result = (run_lockstep if args.lockstep else run)(args.seed, args.quick)
    write_result(args, "learner", result)
    print(json.dumps({k: v for k, v in result.items() if k != "rows"}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
