"""Benchmark of the human grasp motion generator and the reference hand (grasp.synth, grasp.humanhand).

Measures, over catalog objects × grasp types × hand sizes × seeds: generation time per
demonstration, how closely the involved fingertips touch the object at t_end, the deepest fingertip
penetration during the reach, the timing of the maximum grip aperture and its growth with object
size, the shape of the hand speed profile, and the FK/IK round-trip error of the hand; and
(``demonstrator_scene``) the contact and penetration figures of the simulator's demonstrations
(its scene, open-hand start, grasp turned to the robot's eyes).

    graspcycle bench synth [--seed 0] [--quick]

writes bench/results/synth.json.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence

import numpy as np

from bench.common import parse_args, write_result
from grasp.humanhand import N_JOINTS, HumanHand
from grasp.objects import catalog
from grasp.synth import generate_demonstration, grip_aperture
from services.robot_sim import scene

def start_pose(rng: np.random.Generator) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([[0, 0, -1], [0, 1, 0], [1, 0, 0]])
    pose[:3, 3] = (rng.uniform(-0.5, -0.35), rng.uniform(-0.35, -0.1), rng.uniform(0.1, 0.25))
    return pose


def single_peaked(speed: np.ndarray) -> bool:
    peak = int(np.argmax(speed))
    tol = 1e-3 * speed.max()
    return bool(np.all(np.diff(speed[: peak + 1]) > -tol) and np.all(np.diff(speed[peak:]) < tol))


def viewed_demonstrations(models: dict, object_ids: tuple, seeds: tuple, hand_scales: tuple) -> dict:
    """The simulator's demonstrations: the scene's start pose (palm to the robot's eyes), the
    open-hand start and the grasp turned to the robot's eyes (``viewpoint``); the same contact and
    penetration figures as the main sweep."""
    gaps, penetrations, cases = [], [], []
    start = scene.demonstrator_start_pose()
    for object_id in object_ids:
        obj = models[object_id]
        pose = np.eye(4)
        pose[:3, 3] = scene.OBJECT_PLACE + (0.0, 0.0, obj.rest_height)
        for grasp_type in obj.grasp_types:
            for hand_scale in hand_scales:
                for s in seeds:
                    m = generate_demonstration(grasp_type, obj, pose, start, hand_scale=hand_scale, seed=s,
                                               viewpoint=scene.ROBOT_EYES, open_hand_start=True)
                    end = m.index_at(m.phases.t_end)
                    tip_gaps = obj.signed_distance(m.fingertips_world[: end + 1] - pose[:3, 3]) \
                        - HumanHand(hand_scale).tip_radii
                    gaps.extend(np.abs(tip_gaps[-1, m.involved]).tolist())
                    penetrations.append(float(tip_gaps.min()))
                    cases.append((float(tip_gaps.min()), f"{object_id}/{grasp_type}/hand {hand_scale}/seed {s}"))
    gaps_mm = np.array(gaps) * 1000
    return {"demonstrations": len(penetrations),
            "contact_gap_at_t_end_mm": {"median": float(np.median(gaps_mm)), "max": float(gaps_mm.max()),
                                        "goal_max": 2.0},
            "deepest_penetration_during_reach_mm": {
                "median": float(np.median(penetrations) * -1000), "max": float(-1000 * np.min(penetrations)),
                "share_within_goal": float(np.mean(np.array(penetrations) > -0.002)),
                "worst": [{"case": name, "mm": round(-1000 * g, 1)} for g, name in sorted(cases)[:3]]}}


def run(seed: int, quick: bool) -> dict:
    rng = np.random.default_rng(seed)
    models = catalog()
    hand_scales = (1.0,) if quick else (0.85, 1.0, 1.15)
    seeds = (seed,) if quick else tuple(seed + k for k in range(3))
    object_ids = ("cylinder_medium", "sphere_medium", "box_medium", "disc_medium") if quick else sorted(models)
    timings, contact_gaps, penetrations, fractions, bells = [], [], [], [], []
    cases: list[tuple[float, str]] = []
    fractions_by_type: dict[str, list[float]] = {}
    mga: dict[tuple[str, str], dict[float, list[float]]] = {}
    for object_id in object_ids:
        obj = models[object_id]
        pose = np.eye(4)
        pose[:3, 3] = (0.0, 0.0, obj.rest_height)
        for grasp_type in obj.grasp_types:
            for hand_scale in hand_scales:
                for s in seeds:
                    start = start_pose(rng)
                    t0 = time.perf_counter()
                    m = generate_demonstration(grasp_type, obj, pose, start, hand_scale=hand_scale, seed=s)
                    timings.append(time.perf_counter() - t0)
                    radii = HumanHand(hand_scale).tip_radii
                    end = m.index_at(m.phases.t_end)
                    tips = m.fingertips_world[: end + 1] - pose[:3, 3]
                    gaps = obj.signed_distance(tips) - radii
                    contact_gaps.extend(np.abs(gaps[-1, m.involved]).tolist())
                    penetrations.append(float(gaps.min()))
                    cases.append((float(gaps.min()), f"{object_id}/{grasp_type}/hand {hand_scale}/seed {s}"))
                    p = m.phases
                    fractions.append((p.t_pre - p.t_start) / (p.t_end - p.t_start))
                    fractions_by_type.setdefault(grasp_type, []).append(fractions[-1])
                    reach = (m.t >= p.t_start) & (m.t <= p.t_end)
                    speed = np.linalg.norm(np.gradient(m.hand_position[reach], m.t[reach], axis=0), axis=1)
                    bells.append(single_peaked(speed))
                    peak = float(grip_aperture(m.fingertips_world[reach], m.involved).max())
                    mga.setdefault((obj.shape, grasp_type), {}).setdefault(obj.scale, []).append(peak)
    slopes = {}
    for (shape, grasp_type), by_scale in mga.items():
        if len(by_scale) < 2:
            continue
        scales = np.array(sorted(by_scale))
        peaks = np.array([np.mean(by_scale[s]) for s in scales])
        slope, intercept = np.polyfit(scales, peaks, 1)
        fit = slope * scales + intercept
        r2 = 1.0 - np.sum((peaks - fit) ** 2) / max(np.sum((peaks - peaks.mean()) ** 2), 1e-12)
        slopes[f"{shape}/{grasp_type}"] = {"mm_per_unit_scale": round(slope * 1000, 1), "r2": round(float(r2), 3)}

    viewed = viewed_demonstrations(models, object_ids, seeds[:1], hand_scales)

    hand = HumanHand()
    q = hand.couple(rng.uniform(hand.joint_limits[:, 0], hand.joint_limits[:, 1], (20000, N_JOINTS)))
    targets = hand.fingertips(q)
    t0 = time.perf_counter()
    q_ik, _ = hand.inverse(targets)
    ik_time = time.perf_counter() - t0
    ik_error = np.linalg.norm(hand.fingertips(q_ik) - targets, axis=-1)

    contact_mm = np.array(contact_gaps) * 1000
    fractions = np.array(fractions)
    return {
        "benchmark": "synth",
        "seed": seed,
        "quick": quick,
        "demonstrations": len(timings),
        "generation_time_s": {"median": float(np.median(timings)), "p95": float(np.percentile(timings, 95))},
        "contact_gap_at_t_end_mm": {"median": float(np.median(contact_mm)), "p95": float(np.percentile(contact_mm, 95)),
                                    "max": float(contact_mm.max()), "goal_max": 2.0},
        "deepest_penetration_during_reach_mm": {
            "median": float(np.median(penetrations) * -1000),
            "p95": float(-1000 * np.percentile(penetrations, 5)),
            "max": float(-1000 * np.min(penetrations)), "goal_max": 2.0,
            "share_within_goal": float(np.mean(np.array(penetrations) > -0.002)),
            "worst": [{"case": name, "mm": round(-1000 * g, 1)} for g, name in sorted(cases)[:5]]},
        "mga_fraction_of_reach": {"mean": float(fractions.mean()), "std": float(fractions.std()),
                                  "min": float(fractions.min()), "max": float(fractions.max()),
                                  "goal": [0.55, 0.80],
                                  "by_grasp_type_min_max": {t: [round(min(v), 3), round(max(v), 3)]
                                                            for t, v in sorted(fractions_by_type.items())}},
        "mga_growth_with_object_scale": slopes,
        "speed_profile_single_peaked_share": float(np.mean(bells)),
        "demonstrator_scene": viewed,
        "ik_round_trip_mm": {"max": float(ik_error.max() * 1000), "p99": float(np.percentile(ik_error, 99) * 1000),
                             "goal_max": 1.0, "us_per_hand_posture": ik_time / len(q) * 1e6},
    }


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args("synth", argv, __doc__.splitlines()[0])
    result = run(args.seed, args.quick)
    path = write_result(args, "synth", {k: v for k, v in result.items() if k not in ("benchmark", "seed", "quick")})
    print(json.dumps(result, indent=2))
    print(f"→ {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
