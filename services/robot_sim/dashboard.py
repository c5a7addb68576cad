"""robot_sim's Rerun panel (DESIGN §6): the simulated world in the 3-D scene, once per camera set.

``world/robot`` is the robot as a skeleton (one segment from each body of the robot to its
parent), ``world/demonstrator`` the demonstrator's hand and fingertips, ``world/objects`` the
objects on the table, and ``world/base`` the pose of the robot base frame in the world, under
which the other services log what they perceive and plan. This is the simulator's truth, shown
to the person watching; no service reads it back. Paths come from :mod:`services.dashboard`.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from services import dashboard as paths
from services.dashboard import set_sim_time
from services.robot_sim import model as robot
from services.robot_sim.simulator import Simulator

FINGER_COLOURS = np.array([[0, 200, 0], [120, 200, 255], [0, 0, 200], [255, 100, 200], [220, 0, 0]], np.uint8)
"""Thumb green, index light blue, middle dark blue, ring pink, pinkie red (thesis Fig 8.2)."""


def robot_bodies(sim: Simulator) -> np.ndarray:
    """Ids of the robot's bodies below (not including) the base body, whose parents are robot bodies too."""
    model = sim.model
    base = sim.layout.base_body
    inside = {base}
    for body in range(model.nbody):  # parents precede children in MuJoCo's body order
        if int(model.body_parentid[body]) in inside and body != base:
            inside.add(body)
    return np.array(sorted(inside - {base}), dtype=int)


class SceneLogger:
    """Logs the scene of ``sim`` at most once per camera set."""

    def __init__(self, recording: rr.RecordingStream, sim: Simulator) -> None:
        self.recording, self.sim = recording, sim
        self.bodies = robot_bodies(sim)
        self.parents = sim.model.body_parentid[self.bodies]
        self.last_set = -1

    def log(self, stamp_ns: int, set_seq: int) -> None:
        if set_seq == self.last_set:
            return
        self.last_set = set_seq
        sim, rec = self.sim, self.recording
        with sim.lock:
            xpos = sim.data.xpos
            segments = np.stack([xpos[self.parents], xpos[self.bodies]], axis=1)
            base = robot.base_pose(sim.data)
        demonstrator = sim.gt_demonstrator()
        objects = sim.gt_objects()
        set_sim_time(rec, stamp_ns)
        rec.log(paths.BASE, rr.Transform3D(translation=base[:3, 3], mat3x3=base[:3, :3]))
        rec.log(paths.ROBOT, rr.LineStrips3D(segments, radii=0.008, colors=[[150, 150, 160]]))
        rec.log(paths.DEMONSTRATOR, rr.Points3D(
            np.vstack([demonstrator.hand_pose[:3, 3], demonstrator.fingertips]), radii=[0.02] + [0.007] * 5,
            colors=np.vstack([[[230, 170, 140]], FINGER_COLOURS]), labels=["hand", "thumb", "index", "middle",
                                                                           "ring", "pinkie"]))
        if objects.object_ids:
            rec.log(paths.OBJECTS, rr.Points3D(objects.poses[:, :3, 3], radii=0.03, labels=objects.object_ids))
