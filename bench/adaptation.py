"""Benchmark: adaptation of grasp primitives (thesis §8.4.2, Fig 8.11; §8.4.3, Fig 8.12).

    python -m bench.adaptation --seed 0 [--quick]      (or: graspcycle bench adaptation)

Writes ``bench/results/adaptation.json`` and, unless --quick, two PNG plots next to it.
The computation is deterministic; --seed draws the DMP cross-check demonstration.

1. Object scale (Fig 8.11).  For prismatic wrap, tripod and pinch, the Table 8.2 primitive on
   its reference grasp (``grasp.taxonomy``) is adapted to s in {0.5, 0.75, 1, 1.25, 1.5}
   (``grasp.adapt.adapt_to_scale``) and integrated over a 2 s grasp at 100 Hz; reported are the
   maximum grip aperture (thumb to virtual finger) and g = object diameter / maximum aperture,
   the diameter being the thumb-to-virtual-finger distance at the adapted contacts (§8.1.2).
   The baseline are fingertip DMPs after Kroemer et al. (``grasp.baseline``), learned from the
   VSG grasp at s = 1 and adapted by moving their goals to the adapted contacts.
2. Perturbation (Fig 8.12).  Spherical precision at s = 1; a Gaussian pull on the thumb
   (peak 10 m/s^2, sigma 0.2 s) centred at the end of preshape, directed from the thumb
   towards the palm, taken as the hand centre (mean of the palm origin and the five
   fingertips at the end of preshape, the "palm" that the markerless hand frame of Eq 5.24
   is built on).  The drop is the relative loss of aperture at the instant of the
   unperturbed maximum aperture (``*_drop``); the relative loss of the curve's maximum is
   given too (``*_peak_drop``).
3. ``contact_error_mm_max``: largest distance of an involved fingertip from its contact at
   T_end over the twelve Table 8.2 types and all scales.
4. ``integrate_ms``: median CPU time (this thread, so on one core and unaffected by other
   processes on a shared machine) of one 2 s grasp at 100 Hz with hand position DMP,
   orientation DMP, VSG and distance coupling; ``integrate_wall_ms`` is the median wall time.
5. ``dmp_crosscheck``: our position DMP against ``movement_primitives`` on the same
   demonstration (minimum-jerk reach with a lift, drawn from --seed), 10 basis functions each,
   RMSE of the reproduction.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from bench.common import median_time, parse_args, write_result
from grasp import taxonomy as tx
from grasp.adapt import adapt_to_scale
from grasp.baseline import FingertipDMPs
from grasp.dmp import DMP, QuaternionDMP
from grasp.integrate import GraspIntegrator
from grasp.vsg import grip_aperture

SCALES = (0.5, 0.75, 1.0, 1.25, 1.5)
SCALE_TYPES = ("prismatic_wrap", "tripod", "pinch")
PERTURBATION_TYPE = "spherical_precision"
DURATION = 2.0  # s
DT = 0.01  # s, 100 Hz
PULL_PEAK = 10.0  # m/s^2, about 1 g
PULL_SIGMA = 0.2  # s
N_BASIS = 10


def _grasp(params, start, external=None):
    return GraspIntegrator(params, start, duration=DURATION, dt=DT).run(external=external)


def scale_study() -> tuple[dict, dict]:
    """Maximum aperture and g over the scales for VSG and the fingertip-DMP baseline."""
    out: dict = {}
    curves: dict = {}
    for type_id in SCALE_TYPES:
        ref = tx.reference_grasp(type_id)
        base_params = tx.reference_parameters(type_id)
        involved = base_params.fingers_involved
        demo = _grasp(adapt_to_scale(base_params, 1.0), ref.start)
        baseline = FingertipDMPs(N_BASIS).fit(demo.times, demo.fingertips)
        rows = {"vsg": ([], []), "dmp": ([], [])}
        curves[type_id] = {"times": demo.times, "vsg": [], "dmp": []}
        for s in SCALES:
            params = adapt_to_scale(base_params, s)
            diameter = float(grip_aperture(params.contacts, involved))
            vsg_ap = grip_aperture(_grasp(params, ref.start).fingertips, involved)
            baseline.set_goals(np.where(involved[:, None], params.contacts, baseline.goals))
            _, fingertips = baseline.rollout(DT, DURATION)
            dmp_ap = grip_aperture(fingertips, involved)
            for key, ap in (("vsg", vsg_ap), ("dmp", dmp_ap)):
                rows[key][0].append(float(ap.max()) * 1000.0)
                rows[key][1].append(diameter / float(ap.max()))
                curves[type_id][key].append(ap)
        for key, (mga, g) in rows.items():
            out[f"{key}.{type_id}.max_aperture_mm"] = [round(v, 3) for v in mga]
            out[f"{key}.{type_id}.g"] = [round(v, 4) for v in g]
    return out, curves


def perturbation_study() -> tuple[dict, dict]:
    """Gaussian pull on the thumb at the end of preshape: aperture loss, VSG vs DMP."""
    ref = tx.reference_grasp(PERTURBATION_TYPE)
    params = adapt_to_scale(tx.reference_parameters(PERTURBATION_TYPE), 1.0)
    involved = params.fingers_involved
    free = _grasp(params, ref.start)
    n = len(free.times) - 1
    t_pre = params.t_pre * DURATION / params.t_end
    k_pre = int(round(t_pre / DT))
    hand_centre = np.vstack([free.fingertips[k_pre], np.zeros((1, 3))]).mean(axis=0)
    thumb = free.fingertips[k_pre, 0]
    direction = (hand_centre - thumb) / np.linalg.norm(hand_centre - thumb)
    tick_mid = DT * (np.arange(n) + 0.5)
    pull = PULL_PEAK * np.exp(-0.5 * ((tick_mid - t_pre) / PULL_SIGMA) ** 2)
    external = np.zeros((n, 5, 3))
    external[:, 0, :] = pull[:, None] * direction
    pushed = _grasp(params, ref.start, external)
    baseline = FingertipDMPs(N_BASIS).fit(free.times, free.fingertips)
    _, dmp_free = baseline.rollout(DT, DURATION)
    _, dmp_pushed = baseline.rollout(DT, DURATION, external)
    out: dict = {"type": PERTURBATION_TYPE, "pull_peak_m_s2": PULL_PEAK, "pull_sigma_s": PULL_SIGMA,
                 "centre_s": round(t_pre, 4)}
    curves = {"times": free.times, "t_pre": t_pre}
    for key, a, b in (("vsg", free.fingertips, pushed.fingertips), ("dmp", dmp_free, dmp_pushed)):
        ap_free, ap_pushed = grip_aperture(a, involved), grip_aperture(b, involved)
        k_max = int(np.argmax(ap_free))
        out[f"{key}_drop"] = round(float((ap_free[k_max] - ap_pushed[k_max]) / ap_free[k_max]), 4)
        out[f"{key}_peak_drop"] = round(float((ap_free.max() - ap_pushed.max()) / ap_free.max()), 4)
        out[f"{key}_max_aperture_mm"] = round(float(ap_free.max()) * 1000.0, 3)
        curves[key] = (ap_free, ap_pushed)
    return out, curves


def contact_errors() -> dict:
    """Final contact error of the involved fingertips at T_end, all Table 8.2 types x scales."""
    per_type = {}
    for type_id in tx.TABLE_8_2_TYPES:
        ref = tx.reference_grasp(type_id)
        base = tx.reference_parameters(type_id)
        worst = 0.0
        for s in SCALES:
            params = adapt_to_scale(base, s)
            final = _grasp(params, ref.start).fingertips[-1]
            err = np.linalg.norm(final - params.contacts, axis=1)[params.fingers_involved]
            worst = max(worst, float(err.max()))
        per_type[type_id] = round(worst * 1000.0, 4)
    return {"contact_error_mm_max": max(per_type.values()), "contact_error_mm_by_type": per_type}


def _median_cpu_time(fn, repeats: int) -> float:
    """Median over ``repeats`` of the CPU time (s) this thread spends in ``fn()``."""
    samples = []
    for _ in range(repeats):
        start = time.thread_time()
        fn()
        samples.append(time.thread_time() - start)
    return float(np.median(samples))


def integration_time(repeats: int) -> dict:
    """Median CPU and wall time (ms) of one 2 s grasp at 100 Hz with hand and orientation DMPs."""
    ref = tx.reference_grasp("prismatic_wrap")
    params = adapt_to_scale(tx.reference_parameters("prismatic_wrap"), 1.0)
    hand = DMP(3, N_BASIS, start=[0.3, -0.3, 0.9], goal=[0.5, 0.0, 1.0])
    orientation = QuaternionDMP(N_BASIS, goal=[0.0, 0.0, 0.0, 1.0])
    integrator = GraspIntegrator(params, ref.start, duration=DURATION, dt=DT, hand=hand,
                                 orientation=orientation, coupling_gain="default")
    def grasp(g: GraspIntegrator, start: np.ndarray) -> None:
        g.reset(start)
        g.run()

    grasp(integrator, ref.start)  # compile / warm up
    cpu = _median_cpu_time(lambda: grasp(integrator, ref.start), repeats)
    wall = median_time(lambda: grasp(integrator, ref.start), repeats)
    per_type = []
    for type_id in tx.TABLE_8_2_TYPES:
        p = adapt_to_scale(tx.reference_parameters(type_id), max(SCALES))
        start = tx.reference_grasp(type_id).start
        g = GraspIntegrator(p, start, duration=DURATION, dt=DT)
        per_type.append(_median_cpu_time(lambda: grasp(g, start), max(3, repeats // 4)))
    return {
        "integrate_ms": round(cpu * 1000.0, 4),
        "integrate_wall_ms": round(wall * 1000.0, 4),
        "integrate_ms_repeats": repeats,
        "integrate_ms_worst_type_at_s_1.5": round(max(per_type) * 1000.0, 4),
    }


def dmp_crosscheck(seed: int) -> dict:
    """Reproduction RMSE of our LWR-fitted DMP and of movement_primitives' DMP, same demo."""
    from movement_primitives.dmp import DMP as ReferenceDMP

    rng = np.random.default_rng(seed)
    duration = 1.5
    t = np.linspace(0.0, duration, 151)
    phase = t / duration
    min_jerk = 10 * phase**3 - 15 * phase**4 + 6 * phase**5
    start = np.array([0.3, -0.2, 0.9]) + rng.uniform(-0.05, 0.05, 3)
    goal = np.array([0.55, 0.1, 1.05]) + rng.uniform(-0.05, 0.05, 3)
    demo = start + (goal - start) * min_jerk[:, None]
    demo[:, 2] += rng.uniform(0.05, 0.1) * np.sin(np.pi * min_jerk)
    demo[:, 1] += rng.uniform(-0.04, 0.04) * np.sin(2 * np.pi * min_jerk)
    ours = DMP(3, N_BASIS).fit(t, demo)
    _, ours_y = ours.rollout(t[1] - t[0])
    reference = ReferenceDMP(3, execution_time=duration, dt=t[1] - t[0], n_weights_per_dim=N_BASIS)
    reference.imitate(t, demo)
    _, ref_y = reference.open_loop()
    rmse = lambda y: float(np.sqrt(np.mean(np.sum((y[: len(demo)] - demo) ** 2, axis=1)))) * 1000.0  # noqa: E731
    return {
        "dmp_crosscheck.ours_rmse_mm": round(rmse(ours_y), 4),
        "dmp_crosscheck.reference_rmse_mm": round(rmse(ref_y), 4),
        "dmp_crosscheck.n_basis": N_BASIS,
        "dmp_crosscheck.reference": "movement_primitives.dmp.DMP",
    }


def _plots(scale_curves: dict, perturbation_curves: dict, out_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(SCALE_TYPES), 2, figsize=(9, 9), sharex=True)
    for row, type_id in enumerate(SCALE_TYPES):
        c = scale_curves[type_id]
        for col, key in enumerate(("vsg", "dmp")):
            ax = axes[row, col]
            for s, ap in zip(SCALES, c[key]):
                ax.plot(c["times"], ap * 1000.0, label=f"s = {s:g}")
            ax.set_title(f"{type_id} - {'VSG' if key == 'vsg' else 'fingertip DMPs'}")
            ax.set_ylabel("grip aperture (mm)")
    axes[0, 0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.tight_layout()
    first = out_dir / "adaptation_apertures.png"
    fig.savefig(first, dpi=90)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    pc = perturbation_curves
    for key, colour in (("vsg", "tab:blue"), ("dmp", "tab:orange")):
        free, pushed = pc[key]
        ax.plot(pc["times"], free * 1000.0, color=colour, label=f"{key.upper()} free")
        ax.plot(pc["times"], pushed * 1000.0, "--", color=colour, label=f"{key.upper()} pulled")
    ax.axvline(pc["t_pre"], color="grey", lw=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("grip aperture (mm)")
    ax.set_title(f"{PERTURBATION_TYPE}: Gaussian pull on the thumb")
    ax.legend(fontsize=8)
    fig.tight_layout()
    second = out_dir / "adaptation_perturbation.png"
    fig.savefig(second, dpi=90)
    plt.close(fig)
    return [first.name, second.name]


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args("adaptation", argv, __doc__.splitlines()[0])
    t_start = time.perf_counter()
    results: dict = {"scales": list(SCALES), "duration_s": DURATION, "dt_s": DT}
    scale_results, scale_curves = scale_study()
    results.update(scale_results)
    perturbation, perturbation_curves = perturbation_study()
    results["perturbation"] = perturbation
    results.update(contact_errors())
    results.update(integration_time(5 if args.quick else 200))
    results.update(dmp_crosscheck(args.seed))
    if not args.quick:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        results["plots"] = _plots(scale_curves, perturbation_curves, args.out.parent)
    results["wall_s"] = round(time.perf_counter() - t_start, 2)
    path = write_result(args, "adaptation", results)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
