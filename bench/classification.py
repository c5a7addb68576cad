"""Benchmark of the grasp-type classifier (thesis §7.4.1).

    python -m bench.classification --seed 0 [--quick]

Twelve types (Table 8.2), ``n_train`` training demonstrations each and ``n_test`` held-out ones
each from other random seeds and hand sizes (mocap-like, from the shared human-demonstration
generator, segmented and normalised by the learner's pipeline, no labels used). Writes
``bench/results/classification.json``:

* ``accuracy``: held-out demonstrations of trained types assigned to their own primitive;
* ``novelty_recall``: with a third of the types left out of training (three rotations, so
  every type is once novel), held-out demonstrations of the left-out types flagged as new;
* ``confusion``: rows true type, columns predicted primitive (last column ``new``);
* ``selection``: the meta parameters (latent dimension, phase weighting, C, kernel width,
  support factor) chosen by cross-validation on the training demonstrations only
  (``grasp.classify.select_config``), with every grid point's cross-validated scores;

and ``bench/results/classification_latent.png`` (``<out>_latent.png``): the PCA latent space
with every training trajectory and, as background, the regions of an SVC on the trajectories'
end points (the classifier itself works on whole latent trajectories in the chosen number of
latent dimensions, which a plane cannot show; the plot shows the first two).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from bench.common import write_result
from bench.demos import synthetic_demo
from grasp.classify import ClassifierConfig, GraspClassifier, select_config
from grasp.learn import prepare_demonstration
from grasp.taxonomy import TABLE_8_2_TYPES

RESULTS = Path(__file__).resolve().parent / "results"


def demo_trajectories(types: list[str], seeds: list[int], hand_scales: tuple[float, float]
                      ) -> dict[str, list[np.ndarray]]:
    """Segmented, normalised in-hand fingertip trajectories per type (labels not used)."""
    out: dict[str, list[np.ndarray]] = {t: [] for t in types}
    for tid in types:
        for s in seeds:
            scale = float(np.random.default_rng(s + 7).uniform(*hand_scales))
            sd = synthetic_demo(tid, s, "mocap", hand_scale=scale)
            out[tid].append(prepare_demonstration(sd.demo).fingertips)
    return out


def evaluate(train: dict[str, list[np.ndarray]], test: dict[str, list[np.ndarray]],
             known: list[str], config: ClassifierConfig) -> tuple[GraspClassifier, dict[str, list[str | None]]]:
    clf = GraspClassifier(config)
    for tid in known:
        for G in train[tid]:
            clf.add(tid, G, refit=False)
    clf.fit()
    return clf, {tid: [clf.classify(G).primitive_id for G in test[tid]] for tid in test}


def plot_latent(clf: GraspClassifier, train: dict[str, list[np.ndarray]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sklearn.svm import SVC

    types = sorted(train)
    lat = {t: [clf.latent(G.reshape(len(G), 15))[:, :2] for G in train[t]] for t in types}
    ends = np.array([tr[-1] for t in types for tr in lat[t]])
    labels = np.array([i for i, t in enumerate(types) for _ in lat[t]])
    svc = SVC(kernel="rbf", gamma="scale", C=10.0).fit(ends, labels)
    allp = np.concatenate([np.concatenate(lat[t]) for t in types])
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pad = 0.1 * (hi - lo)
    gx, gy = np.meshgrid(np.linspace(lo[0] - pad[0], hi[0] + pad[0], 300),
                         np.linspace(lo[1] - pad[1], hi[1] + pad[1], 300))
    zz = svc.predict(np.c_[gx.ravel(), gy.ravel()]).reshape(gx.shape)
    cmap = plt.get_cmap("tab20", len(types))
    fig, ax = plt.subplots(figsize=(9, 7), dpi=110)
    ax.contourf(gx, gy, zz, levels=np.arange(len(types) + 1) - 0.5, cmap=cmap, alpha=0.25)
    for i, t in enumerate(types):
        for j, tr in enumerate(lat[t]):
            ax.plot(tr[:, 0], tr[:, 1], color=cmap(i), lw=0.8, label=t if j == 0 else None)
            ax.plot(tr[-1, 0], tr[-1, 1], "o", color=cmap(i), ms=3)
    ax.set_xlabel("latent 1 (m)")
    ax.set_ylabel("latent 2 (m)")
    ax.set_title(f"PCA latent space of fingertip configurations (§7.4.1), first 2 of "
                 f"{clf.config.n_components} dimensions\n"
                 "lines: training trajectories Tstart→Tend; background: end-point regions")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="a few seconds, for CI")
    ap.add_argument("--out", type=Path, default=RESULTS / "classification.json")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    types = list(TABLE_8_2_TYPES[:3] if args.quick else TABLE_8_2_TYPES)
    n_train, n_test = (3, 1) if args.quick else (10, 20)
    base = 10_000 * (args.seed + 1)
    train = demo_trajectories(types, [base + i for i in range(n_train)], (0.85, 1.15))
    test = demo_trajectories(types, [base + 500 + i for i in range(n_test)], (0.85, 1.15))

    t_sel = time.perf_counter()
    selection = select_config([G for t in types for G in train[t]], [t for t in types for _ in train[t]],
                              n_folds=3 if args.quick else 5, n_novel_groups=2 if args.quick else 3)
    t_sel = time.perf_counter() - t_sel
    config = selection.config
    clf, pred = evaluate(train, test, types, config)
    correct = sum(p == t for t in types for p in pred[t])
    total = sum(len(pred[t]) for t in types)
    columns = types + ["new"]
    confusion = {t: {c: 0 for c in columns} for t in types}
    for t in types:
        for p in pred[t]:
            confusion[t][p or "new"] += 1

    n_rot = 3
    novel_flagged, novel_total, rotations = 0, 0, []
    for r in range(n_rot):
        novel = types[r::n_rot]
        known = [t for t in types if t not in novel]
        _, pr = evaluate(train, {t: test[t] for t in novel}, known, config)
        flagged = sum(p is None for t in novel for p in pr[t])
        count = sum(len(pr[t]) for t in novel)
        novel_flagged += flagged
        novel_total += count
        rotations.append({"novel": novel, "flagged_frac": flagged / count,
                          "claimed_by": {t: sorted({p for p in pr[t] if p}) for t in novel}})
    RESULTS.mkdir(parents=True, exist_ok=True)
    png = args.out.with_name(f"{args.out.stem}_latent.png")
    plot_latent(clf, train, png)
    state = clf.to_dict()
    out = {"types": types, "n_train": n_train,
           "n_test": n_test, "accuracy": correct / total,
           "novelty_recall": novel_flagged / novel_total, "novelty_rotations": rotations,
           "confusion": confusion, "classifier_config": state["config"],
           "spread_m": clf.spread, "support_radius_m": clf.support_radius,
           "selection": {"on": "training demonstrations only", "chosen": state["config"],
                         "wall_time_s": t_sel, "grid": selection.scores},
           "latent_png": png.name, "goals": {"accuracy": 0.95, "novelty_recall": 0.9},
           "wall_time_s": time.perf_counter() - t0, "load_avg_1_5_15": list(os.getloadavg())}
    write_result(args, "classification", out)
    print(json.dumps({k: out[k] for k in ("accuracy", "novelty_recall", "wall_time_s")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
