"""Synthetic demonstrations for the estimation and classification benchmarks and tests.

Wraps the shared human-demonstration generator (``grasp.synth``, not the VSG model) and turns
its mocap-like and stereo-like samples into ``grasp.demo.Demonstration`` objects.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.spatial.transform import Rotation

from grasp import objects, synth
from grasp.demo import Demonstration, from_marker_tracks

Mode = Literal["mocap", "stereo"]
TABLE_HEIGHT_M = 0.75


@dataclass
class SyntheticDemo:
    demo: Demonstration
    motion: synth.HumanGraspMotion
    """Ground truth (phases, fingertips in the hand frame, contacts)."""


def objects_for(grasp_type: str) -> list[objects.ObjectModel]:
    return [o for o in objects.catalog().values() if grasp_type in o.grasp_types]


def synthetic_demo(grasp_type: str, seed: int, mode: Mode = "mocap", *,
                   hand_scale: float | None = None, object_size: str | None = None,
                   speed: float | None = None, gaps: bool = True) -> SyntheticDemo:
    """One human-like demonstration of ``grasp_type``: random object size, object position,
    start pose, pace and hand size (unless given), sampled like mocap (100 Hz, 0.5 mm noise,
    occasional gaps) or like stereo tracking (25 Hz, 4 mm noise)."""
    rng = np.random.default_rng(seed)
    candidates = objects_for(grasp_type)
    if object_size is not None:
        candidates = [o for o in candidates if o.size == object_size]
    obj = candidates[int(rng.integers(len(candidates)))]
    position = np.array([0.55, 0.0, TABLE_HEIGHT_M + obj.rest_height]) + \
        rng.uniform(-0.05, 0.05, 3) * [1, 1, 0]
    object_pose = objects.pose_matrix(position, np.array([1.0, 0.0, 0.0, 0.0]))
    grasp_world = object_pose @ obj.grasps[grasp_type].hand_pose
    start = grasp_world.copy()
    start[:3, 3] += np.array([-0.25, -0.2, 0.1]) + rng.uniform(-0.04, 0.04, 3)
    start[:3, :3] = Rotation.from_rotvec(rng.normal(0.0, 0.2, 3)).as_matrix() @ grasp_world[:3, :3]
    scale = float(rng.uniform(0.85, 1.15)) if hand_scale is None else hand_scale
    pace = float(rng.uniform(0.8, 1.2)) if speed is None else speed
    motion = synth.generate_demonstration(grasp_type, obj, object_pose, start, hand_scale=scale,
                                          speed=pace, seed=seed, rate_hz=100.0)
    if mode == "mocap":
        s = synth.sample_mocap(motion, 100.0, 0.0005, gap_prob=0.002 if gaps else 0.0, seed=seed)
        tracks = {name: s.markers[:, i] for i, name in enumerate(s.marker_names)}
        demo = from_marker_tracks(s.t, tracks, hand_length_m=motion.hand_length,
                                  object_position=position)
    elif mode == "stereo":
        s = synth.sample_stereo(motion, 25.0, 0.004, seed=seed)
        demo = Demonstration(t=s.t, hand_position=s.hand_position, fingertips=s.fingertips,
                             source="stereo", hand_length_m=motion.hand_length,
                             object_position=position)
    else:
        raise ValueError(f"mode must be 'mocap' or 'stereo', got {mode!r}")
    return SyntheticDemo(demo=demo, motion=motion)
