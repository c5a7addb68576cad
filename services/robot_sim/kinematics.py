"""Pinocchio kinematics of the same ARMAR-IIIb MJCF file the simulator runs.

Pinocchio's MJCF loader (``pin.buildModelFromMJCF``) reads the bodies, joints, inertias and
sites of ``models/armar3b.xml`` (a flat file with a fixed base: the platform's X/Y slides and
yaw hinge are ordinary joints). It ignores actuators, sensors, equality constraints (the
ring/pinkie coupling) and cameras; :func:`load_pinocchio_model` adds one frame per camera,
in the OpenCV convention (x right, y down, z along the view), so ``frame_pose(..., "left_wide")``
equals :func:`services.robot_sim.model.camera_pose_opencv` of the simulator.

Frames: every body (``pin.BODY``), every site (``pin.OP_FRAME``: hand frames, fingertips,
TCP, markers, F/T, IMU) and the four cameras. Configurations: Pinocchio's ``q`` has one entry
per joint like MuJoCo's ``qpos``; :class:`JointOrder` converts between the two by name, also
for a composed scene model (objects with free joints, the demonstrator) as long as the robot's
joint names are not prefixed.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from services.robot_sim.model import CAMERAS, MODEL_PATH, load_model

_MJ_TO_CV = np.diag([1.0, -1.0, -1.0])


def load_pinocchio_model(mj_model: mujoco.MjModel | None = None) -> tuple[pin.Model, pin.Data]:
    """Build the Pinocchio model of ``armar3b.xml`` with the camera frames added.

    ``mj_model`` (the compiled robot, loaded if not given) supplies the camera placements.
    """
    mj_model = load_model() if mj_model is None else mj_model
    model = pin.buildModelFromMJCF(str(MODEL_PATH))
    for name in CAMERAS:
        cam_id = mj_model.camera(name).id
        body_name = mj_model.body(mj_model.cam_bodyid[cam_id]).name
        body_frame = model.frames[model.getFrameId(body_name, pin.BODY)]
        w, x, y, z = mj_model.cam_quat[cam_id]
        rotation = pin.Quaternion(w, x, y, z).toRotationMatrix() @ _MJ_TO_CV
        in_body = pin.SE3(rotation, mj_model.cam_pos[cam_id].copy())
        model.addFrame(pin.Frame(name, body_frame.parentJoint, body_frame.placement * in_body, pin.OP_FRAME))
    return model, model.createData()


@dataclass(frozen=True)
class JointOrder:
    """Index maps between MuJoCo ``qpos`` and Pinocchio ``q`` (all joints are 1-DoF).

    ``q_pin = qpos[self.qpos_of_q]`` and ``qpos[self.qpos_of_q] = q_pin``.
    """

    names: tuple[str, ...]
    """Joint names in Pinocchio order."""
    qpos_of_q: np.ndarray
    """For each Pinocchio q index, the MuJoCo qpos address."""

    @classmethod
    def between(cls, mj_model: mujoco.MjModel, model: pin.Model) -> "JointOrder":
        names, addresses = [], []
        for joint_id in range(1, model.njoints):
            joint = model.joints[joint_id]
            if joint.nq != 1:
                raise ValueError(f"joint {model.names[joint_id]} has nq={joint.nq}; expected 1-DoF joints only")
            names.append(model.names[joint_id])
            addresses.append((joint.idx_q, mj_model.jnt_qposadr[mj_model.joint(model.names[joint_id]).id]))
        addresses.sort()
        return cls(tuple(names), np.array([adr for _, adr in addresses], dtype=int))

    def to_pinocchio(self, qpos: np.ndarray) -> np.ndarray:
        """Pinocchio q from a MuJoCo qpos (robot part only)."""
        return np.asarray(qpos, dtype=float)[self.qpos_of_q]

    def to_mujoco(self, q: np.ndarray, qpos: np.ndarray) -> np.ndarray:
        """Write Pinocchio q into (a copy of) a MuJoCo qpos and return it."""
        out = np.array(qpos, dtype=float)
        out[self.qpos_of_q] = q
        return out


def q_indices(model: pin.Model, names) -> np.ndarray:
    """Pinocchio q (= v) indices of the named joints, in the given order (e.g. an arm group)."""
    indices = []
    for name in names:
        if not model.existJointName(name):
            raise KeyError(f"no joint named {name!r}")
        indices.append(model.joints[model.getJointId(name)].idx_q)
    return np.array(indices, dtype=int)


def frame_pose(model: pin.Model, data: pin.Data, q: np.ndarray, name: str) -> np.ndarray:
    """World pose T_world_frame (4×4) of a named frame (site, body or camera) at q."""
    frame_id = model.getFrameId(name)
    if frame_id >= model.nframes:
        raise KeyError(f"no frame named {name!r}")
    pin.forwardKinematics(model, data, q)
    return pin.updateFramePlacement(model, data, frame_id).homogeneous


def frame_jacobian(model: pin.Model, data: pin.Data, q: np.ndarray, name: str) -> np.ndarray:
    """6×nv Jacobian of a named frame, rows (linear; angular), world-aligned axes at the frame origin."""
    frame_id = model.getFrameId(name)
    if frame_id >= model.nframes:
        raise KeyError(f"no frame named {name!r}")
    return pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL_WORLD_ALIGNED)
