"""Train the fingertip AR(2) motion models (Eq 5.19–5.22) on simulator sequences and ship them.

The thesis trained on manually labelled image sequences. Here the labels come from robot_sim:
the demonstrator's true fingertips of grasp demonstrations of every grasp type, projected at
the camera rate into a foveal camera held still at its pose at the start of the sequence (the
tracker compensates the head's own motion separately, so the models learn the hand's motion
alone). Run ``python -m services.perception.train_ar2`` to rewrite ``params/ar2.npz``.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from services.perception.ar2 import DEFAULT_PARAMETERS, FingertipMotionModel  # noqa: E402
from services.perception.stereo import project  # noqa: E402


def training_sequences(seeds: int = 3, camera: str = "left_foveal") -> list[np.ndarray]:
    """Fingertip pixel sequences (T, 5, 2), one per demonstration, at the camera rate."""
    from grasp.objects import GRASP_TYPES
    from services.robot_sim.simulator import SimConfig, Simulator

    sim = Simulator(SimConfig(objects=("cylinder_medium",), cameras=(camera,)))
    step = sim.ticks_per_camera_set
    out = []
    for grasp_type in GRASP_TYPES:
        objects = [o for o in sim.catalog if grasp_type in sim.catalog[o].grasps]
        for seed in range(seeds):
            object_id = objects[seed % len(objects)]
            sim.reset(seed=seed)
            sim.spawn([object_id], sim.default_object_pose(object_id)[None])
            sim.demonstrate(grasp_type, object_id, hand_scale=float(0.9 + 0.1 * seed), seed=seed)
            K, T = sim.intrinsics(camera), sim.true_camera_pose(camera)
            tips = sim.playback.fingertips[::step]  # (T, 5, 3) world
            uv, _ = project(tips.reshape(-1, 3), K, T)
            out.append(uv.reshape(-1, 5, 2))
            sim.playback = None
    sim.close()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m services.perception.train_ar2", description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="demonstrations per grasp type")
    args = parser.parse_args(argv)
    sequences = training_sequences(args.seeds)
    model = FingertipMotionModel.train(sequences)
    model.save(DEFAULT_PARAMETERS)
    print(f"trained on {len(sequences)} sequences ({sum(len(s) for s in sequences)} frames) → {DEFAULT_PARAMETERS}")
    print("mean model A1 diag", np.diag(model.mean.A1).round(3), "A2 diag", np.diag(model.mean.A2).round(3))
    print("link model A1 diag", np.diag(model.links.A1).round(3), "A2 diag", np.diag(model.links.A2).round(3))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
