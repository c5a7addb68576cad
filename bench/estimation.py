"""Benchmark of the VSG estimation scheme (thesis §8.3.1, Tables 8.1–8.3).

    python -m bench.estimation --seed 0 [--quick] [--choose-gamma]

Writes ``bench/results/estimation.json``:

* ``recovery_rel_error_max``: VSG-simulated grasps (the Table 8.2 parameters of every type on
  grasp-core's reference geometry, 2 s at 40 Hz, preshape ending at 0.66 Tend plus a Gaussian
  repelling perturbation centred there, known to the estimator as f_e), worst relative
  parameter error over types (goal <= 0.01).
* ``methods.<name>.<marker|markerless>.{iterations,runtime_s,cpu_s,feasible_frac}``: the same
  subsets of 8 mocap-like and 8 stereo-like demonstrations solved by the proposed scheme and by
  NLopt's MMA, TNEWTON_PRECOND, LBFGS, SLSQP and VAR2 on the same objective (Table 8.1), from
  the same start (the typical Table 8.2 sizes), NLopt stopping at the scheme's LM tolerance
  (relative step), everything on one BLAS thread; wall and CPU time (``cpu_s``).
* ``reproduction_mm.<marker|markerless>.<type>``: mean fingertip deviation between demonstration
  and reproduction under the demonstrated conditions (the primitive ``learn_primitive`` returns:
  the scheme's estimate refined on the reproduced motion, ``grasp.estimate.refine_by_reproduction``);
  ``reproduction_scheme_mm`` the same with the scheme's estimate alone (on the thesis's VSG
  instance, before the refinement).
* ``consistency_cv.<type>``: mean coefficient of variation of the parameters learned from four
  demonstrations of the type (Table 8.3).
* ``learn_one_s_p50``: median wall time of ``learn_primitive`` (segmentation to parameters);
  ``learn_one_cpu_s_p50`` its CPU time (one core; on a loaded machine the wall time is longer).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from bench.common import write_result
from bench.demos import synthetic_demo
from grasp import taxonomy, vsg
from grasp.estimate import (DEFAULT_GAMMA, EstimationConfig, build_observations,
                            estimate_parameters, fingertip_derivatives, fuse, reproduce,
                            subset_indices)
from grasp.integrate import rk4_step
from grasp.learn import (estimation_config_for, learn_primitive, prepare_demonstration,
                         reproduction_error_m)
from grasp.normalize import hand_length_ratio

RESULTS = Path(__file__).resolve().parent / "results"
NLOPT_METHODS = ("MMA", "TNEWTON_PRECOND", "LBFGS", "SLSQP", "VAR2")
RECOVERY_CONFIG = EstimationConfig(interleaved=False, max_sweeps=60, epsilon=1e-5)
"""Simulated grasps follow the model exactly: contiguous subsets of 20 frames as in §8.3.1,
and sweeps until the change per sweep is below 1e-5 (the block-coordinate iteration of
Eq 6.9 converges slowly on the stiff types)."""
FIVE_FINGER = {t for t in taxonomy.TABLE_8_2_TYPES
               if all(taxonomy.grasp_type(t).fingers_involved)}


# ----------------------------------------------------------------------------- recovery


def simulate_vsg_grasp(type_id: str, t_end: float = 2.0, rate_hz: float = 40.0,
                       perturbation: float = 0.5, width_s: float = 0.1, h: float = 1e-3):
    """A VSG-simulated grasp (§8.3.1): the type's Table 8.2 parameters, preshape ending at
    0.66 Tend, and a Gaussian repelling force (m/s^2) from the fingertips' centre, centred at
    Tpre. RK4 with step ``h`` on grasp-core's ``vsg_acceleration``; sampled at ``rate_hz``.
    Returns (params, t, x, external) with x (T, 5, 3)."""
    p = taxonomy.reference_parameters(type_id).replace(t_pre=0.66 * t_end, t_end=t_end)
    x = taxonomy.reference_grasp(type_id).start.copy()

    def external(xs: np.ndarray, t: float) -> np.ndarray:
        d = xs - xs.mean(axis=0)
        return perturbation * np.exp(-0.5 * ((t - p.t_pre) / width_s) ** 2) * \
            d / np.linalg.norm(d, axis=1, keepdims=True)

    def deriv(t: float, y: np.ndarray) -> np.ndarray:
        xs, vs = y[:15].reshape(5, 3), y[15:].reshape(5, 3)
        return np.concatenate([vs.ravel(), vsg.vsg_acceleration(xs, vs, t, p, external(xs, t)).ravel()])

    y = np.concatenate([x.ravel(), np.zeros(15)])
    n = int(round(t_end / h))
    every = int(round(1.0 / (rate_hz * h)))
    ts, xs, fe = [], [], []
    for k in range(n + 1):
        t = k * h
        if k % every == 0:
            ts.append(t)
            xs.append(y[:15].reshape(5, 3).copy())
            fe.append(external(xs[-1], t))
        y = rk4_step(deriv, t, y, h)
    return p, np.array(ts), np.array(xs), np.array(fe)


def recovery(types: list[str], cfg: EstimationConfig, noise_m: float = 0.0, seed: int = 0) -> dict:
    """Relative parameter errors on VSG-simulated grasps (positions only). ``noise_m``: the
    standard deviation of Gaussian noise added to the positions (mocap-like 0.5 mm); noisy
    positions are differentiated with the learner's Savitzky-Golay filters, noise-free ones
    without smoothing."""
    per_type = {}
    rng = np.random.default_rng(seed)
    for tid in types:
        p, t, x, fe = simulate_vsg_grasp(tid)
        if noise_m > 0.0:
            x = x + rng.normal(0.0, noise_m, x.shape)
            xs, v, a, kappa = fingertip_derivatives(t, x, breaks=(p.t_pre,))
        else:
            xs, v, a, kappa = fingertip_derivatives(t, x, breaks=(p.t_pre,), window_s=0.0)
        obs = build_observations(t, xs, v, a, p, external=fe, kappa=kappa)
        res = estimate_parameters(obs, cfg)
        rel = np.abs(res.k - p.stiffness) / p.stiffness
        per_type[tid] = {"rel_error_max": float(rel.max()), "feasible_frac": res.feasible_fraction,
                         "runtime_s": res.runtime_s, "k": res.k.tolist()}
    return {"recovery_rel_error_max": max(v["rel_error_max"] for v in per_type.values()),
            "recovery": per_type}


def choose_gamma(types: list[str], grid: list[float], noise_levels: tuple[float, ...] = (0.0, 0.0005)
                 ) -> dict:
    """The Tikhonov gamma (Eq 6.38) chosen on simulated data: for every grid value, the worst
    relative recovery error over ``types`` on noise-free and on noisy (mocap-like, 0.5 mm)
    VSG-simulated grasps, with the recovery benchmark's settings; the choice by
    :func:`pick_gamma`."""
    out: dict[str, dict[str, float]] = {}
    for noise in noise_levels:
        key = f"noise_{1000 * noise:g}mm"
        out[key] = {}
        for g in grid:
            cfg = replace(RECOVERY_CONFIG, gamma=g)
            out[key][str(g)] = recovery(types, cfg, noise_m=noise)["recovery_rel_error_max"]
    return {"gamma_grid": out, "gamma_best": pick_gamma(out)}


def pick_gamma(grid: dict[str, dict[str, float]], goal: float = 0.01) -> float:
    """Among the gammas that still recover noise-free grasps to the recovery goal, the one with
    the smallest worst error on the noisy ones. (The smallest noisy error alone would pick a
    gamma so large that every constant is 0, whose relative error is exactly 1.)"""
    clean = grid["noise_0mm"]
    noisy = grid[max((k for k in grid if k != "noise_0mm"), default="noise_0mm")]
    candidates = [g for g in clean if clean[g] <= goal] or [min(clean, key=clean.get)]
    return float(min(candidates, key=lambda g: noisy[g]))


# ----------------------------------------------------------------------------- Table 8.1


def _objective(sub, gamma: float):
    """g_E(k) of all 11 constants on one subset (the same objective as the scheme, W = I)."""
    X = np.concatenate([sub.X[g] for g in ("finger", "contact", "stabilisation")], axis=2)
    V = np.concatenate([sub.V[g] for g in ("finger", "contact", "stabilisation")], axis=2)
    X = X.reshape(-1, 11)
    V = V.reshape(-1, 11)
    y = (sub.accel - sub.known).ravel()
    n = y.size

    def f(k: np.ndarray, grad: np.ndarray) -> float:
        sq = np.sqrt(np.maximum(k, 1e-12))
        r = X @ k - 2.0 * V @ sq - y
        if grad.size:
            J = X - V / sq[None, :]
            grad[:] = 2.0 * (J.T @ r) / n + 2.0 * gamma * k
        return float(r @ r / n + gamma * k @ k)
    return f


def solve_nlopt(method: str, sub, k0: np.ndarray, gamma: float, maxeval: int,
                xtol_rel: float) -> tuple[np.ndarray, int]:
    """One NLopt solve of all eleven constants on one subset from ``k0``, stopping at the
    relative step ``xtol_rel`` (the scheme's LM tolerance, for a like-for-like comparison)."""
    import nlopt

    count = [0]
    f = _objective(sub, gamma)

    def wrapped(k, grad):
        count[0] += 1
        return f(k, grad)
    opt = nlopt.opt(getattr(nlopt, "LD_" + method), 11)
    opt.set_lower_bounds(np.zeros(11))
    opt.set_upper_bounds(np.full(11, 1e4))
    opt.set_min_objective(wrapped)
    opt.set_xtol_rel(xtol_rel)
    opt.set_maxeval(maxeval)
    best = {"k": np.asarray(k0, float), "f": np.inf}

    def tracked(k, grad):
        value = wrapped(k, grad)
        if value < best["f"]:
            best["k"], best["f"] = np.array(k), value
        return value
    opt.set_min_objective(tracked)
    try:
        k = opt.optimize(np.asarray(k0, float))
    except (nlopt.RoundoffLimited, nlopt.runtime_error, ValueError, RuntimeError):
        k = best["k"]  # the algorithm gave up: keep its best point so far
    return np.asarray(k), count[0]


def table_8_1(n_demos: int, seed: int, quick: bool) -> dict:
    """Table 8.1: the proposed scheme and NLopt algorithms on the same subsets."""
    methods: dict[str, dict] = {"proposed": {}}
    for m in NLOPT_METHODS:
        methods[m] = {}
    maxeval = 100 if quick else 10000
    for mode, key in (("mocap", "marker"), ("stereo", "markerless")):
        subsets, cfgs = [], []
        for j in range(n_demos):
            tid = taxonomy.TABLE_8_2_TYPES[j % len(taxonomy.TABLE_8_2_TYPES)]
            sd = synthetic_demo(tid, seed * 1000 + j, mode)
            prep = prepare_demonstration(sd.demo, grasp_type=tid)
            cfg = estimation_config_for(sd.demo.dt, seed=seed)
            subsets.append((prep.observations,
                            subset_indices(prep.observations.n_frames, cfg.subset_size,
                                           cfg.interleaved)))
            cfgs.append(cfg)
        # proposed: the whole scheme per demonstration (all outer iterations); its last pass's
        # subset solutions are counted. ``one_pass``: the scheme stopped after its first pass
        # over the subsets (max_outer = 1), the same amount of work as one NLopt solve per
        # subset from the same start, for a like-for-like runtime.
        for name, outer in (("proposed", None), ("one_pass", 1)):
            t0, c0 = time.perf_counter(), time.process_time()
            feas, iters, n_sub, sweeps = [], 0, 0, 0
            for (obs, _), cfg in zip(subsets, cfgs):
                res = estimate_parameters(obs, cfg if outer is None else replace(cfg, max_outer=outer))
                feas += [s.feasible for s in res.subsets]
                iters += res.lm_iterations
                n_sub += len(res.subsets)
                sweeps += sum(s.sweeps for s in res.subsets)
            figures = {"iterations": iters / max(n_sub, 1), "runtime_s": time.perf_counter() - t0,
                       "cpu_s": time.process_time() - c0, "feasible_frac": float(np.mean(feas)), "n_subsets": n_sub,
                       "sweeps_per_subset": sweeps / max(n_sub, 1)}
            if name == "proposed":
                methods["proposed"][key] = figures
            else:
                methods["proposed"][key]["one_pass"] = figures
        for m in NLOPT_METHODS:
            t0, c0 = time.perf_counter(), time.process_time()
            feas, iters, n_sub = [], 0, 0
            for (obs, idx_list), cfg in zip(subsets, cfgs):
                sols = []
                for idx in idx_list:
                    k, it = solve_nlopt(m, obs.subset(idx), np.array(cfg.initial), cfg.gamma,
                                        maxeval, cfg.lm_tolerance)
                    sols.append(k)
                    iters += it
                    n_sub += 1
                _, keep = fuse(np.stack(sols), cfg.feasible_tolerance, cfg.null_fraction)
                feas += list(keep)
            methods[m][key] = {"iterations": iters / max(n_sub, 1),
                               "runtime_s": time.perf_counter() - t0,
                               "cpu_s": time.process_time() - c0,
                               "feasible_frac": float(np.mean(feas)), "n_subsets": n_sub}
    return {"methods": methods, "runtime_vs_nlopt": runtime_vs_nlopt(methods)}


def runtime_vs_nlopt(methods: dict) -> dict:
    """Per data kind: the fastest NLopt method whose feasible fraction reaches ours, and its
    runtime divided by ours (goal >= 10), for the whole scheme and for its first pass; by wall
    time and by CPU time (``_cpu``: on the shared machine the wall time depends on the load)."""
    out = {}
    for key, ours in methods["proposed"].items():
        reaching = {m: methods[m][key]["runtime_s"] for m in NLOPT_METHODS
                    if methods[m][key]["feasible_frac"] >= ours["feasible_frac"]}
        if not reaching:
            out[key] = {"fastest_reaching": None}
            continue
        best = min(reaching, key=reaching.get)
        out[key] = {"fastest_reaching": best, "nlopt_runtime_s": reaching[best],
                    "factor": reaching[best] / ours["runtime_s"],
                    "factor_one_pass": reaching[best] / ours["one_pass"]["runtime_s"],
                    "nlopt_cpu_s": methods[best][key]["cpu_s"],
                    "factor_cpu": methods[best][key]["cpu_s"] / ours["cpu_s"],
                    "factor_one_pass_cpu": methods[best][key]["cpu_s"] / ours["one_pass"]["cpu_s"]}
    return out


# ----------------------------------------------------------------------------- learning


def scheme_reproduction_mm(demo, grasp_type: str, primitive) -> float:
    """Mean fingertip deviation (mm) of the reproduction with the scheme's estimate alone (the
    fused constants of its last pass), on the VSG instance it estimated them for."""
    prep = prepare_demonstration(demo, grasp_type=grasp_type)
    k = np.array(primitive.diagnostics["estimation"]["history"][-1])
    rep = reproduce(prep.geometry.replace(stiffness=k), prep.fingertips[0], prep.t_vsg)
    dev = np.linalg.norm(rep - prep.fingertips, axis=2)[:, prep.geometry.fingers_involved]
    return float(1000.0 * dev.mean() * hand_length_ratio(demo.hand_length_m))


def learning_figures(types: list[str], seed: int, n_consistency: int) -> dict:
    """Reproduction error per type (mocap-like and stereo-like), consistency over
    ``n_consistency`` mocap-like demonstrations, and the learning time."""
    repro: dict[str, dict[str, float]] = {"marker": {}, "markerless": {}}
    scheme: dict[str, dict[str, float]] = {"marker": {}, "markerless": {}}
    times: list[float] = []
    cpu: list[float] = []
    consistency: dict[str, float] = {}
    for tid in types:
        ks = []
        for j in range(n_consistency):
            sd = synthetic_demo(tid, seed * 1000 + 100 + j, "mocap")
            t0, c0 = time.perf_counter(), time.process_time()
            lp = learn_primitive(sd.demo, grasp_type=tid, seed=seed)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            ks.append(lp.vsg.stiffness)
            if j == 0:
                repro["marker"][tid] = 1000.0 * reproduction_error_m(lp)
                scheme["marker"][tid] = scheme_reproduction_mm(sd.demo, tid, lp)
        K = np.stack(ks)
        mean = K.mean(axis=0)
        used = mean > 1e-3 * max(mean.max(), 1e-12)
        consistency[tid] = float(np.mean(K.std(axis=0)[used] / mean[used])) if used.any() else float("nan")
        sd = synthetic_demo(tid, seed * 1000 + 200, "stereo")
        lp = learn_primitive(sd.demo, grasp_type=tid, seed=seed)
        repro["markerless"][tid] = 1000.0 * reproduction_error_m(lp)
        scheme["markerless"][tid] = scheme_reproduction_mm(sd.demo, tid, lp)
    return {"reproduction_mm": repro, "reproduction_scheme_mm": scheme,
            "consistency_cv": consistency,
            "learn_one_s_p50": statistics.median(times), "learn_one_s_all": times,
            "learn_one_cpu_s_p50": statistics.median(cpu)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="a few seconds, for CI")
    ap.add_argument("--choose-gamma", action="store_true",
                    help="also sweep the Tikhonov gamma on simulated data")
    ap.add_argument("--out", type=Path, default=RESULTS / "estimation.json")
    args = ap.parse_args(argv)
    types = list(taxonomy.TABLE_8_2_TYPES)
    t0 = time.perf_counter()
    out: dict = {"gamma": DEFAULT_GAMMA,
                 "blas_threads": 1}
    # One BLAS thread for every method (the scheme uses one anyway, grasp.estimate), so that
    # NLopt's objective is not slowed by thread wake-ups either: the comparison is on one core.
    with threadpool_limits(limits=1):
        out.update(recovery(["tripod"], EstimationConfig(interleaved=False)) if args.quick
                   else recovery(types, RECOVERY_CONFIG))
        out.update(table_8_1(1 if args.quick else 8, args.seed, args.quick))
        out.update(learning_figures(types[:1] if args.quick else types, args.seed,
                                    1 if args.quick else 4))
        if args.choose_gamma:
            out.update(choose_gamma(types, [0.0, 1e-9, 1e-7, 1e-5, 1e-3]))
    out["goals"] = {"recovery_rel_error_max": 0.01, "feasible_frac_marker": 0.90,
                    "feasible_frac_markerless": 0.80, "runtime_factor_vs_nlopt": 10.0,
                    "reproduction_mm_five_finger_marker": 5.0,
                    "reproduction_mm_other_marker": 10.0, "reproduction_mm_markerless": 10.0,
                    "learn_one_s_p50": 1.0}
    out["five_finger_types"] = sorted(FIVE_FINGER)
    out["wall_time_s"] = time.perf_counter() - t0
    out["load_avg_1_5_15"] = list(os.getloadavg())
    write_result(args, "estimation", out)
    print(json.dumps({k: out[k] for k in ("recovery_rel_error_max", "learn_one_s_p50")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
