"""Gaze: head and eye joint targets that make both foveal cameras look at a 3-D point.

The six gaze joints (``Neck_1_Pitch``, ``Neck_3_Yaw``, ``Head_Tilt`` (upper neck pitch, needed to
look down at the table), ``Cameras``, ``Eye_Left``, ``Eye_Right``) are found by bounded least
squares (scipy) on the robot's own kinematics: the residuals are the point's normalised image
coordinates in the two foveal cameras (zero when it sits on both optical axes), plus a small pull
of the upper neck and eye joints towards zero, so the lower neck takes the coarse motion and the
eyes the vergence, as on the real head.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.optimize import least_squares

from services.robot_sim import model as robot

GAZE_JOINTS = ("Neck_1_Pitch", "Neck_3_Yaw", "Head_Tilt", "Cameras", "Eye_Left", "Eye_Right")
GAZE_CAMERAS = ("left_foveal", "right_foveal")
EYE_PULL = 0.05
"""Weight (per rad) of the upper neck and eye joints' pull towards zero, relative to the image residuals."""


def look_at(model: mujoco.MjModel, qpos: np.ndarray, point_world: np.ndarray) -> dict[str, float]:
    """Gaze joint targets (rad) that centre ``point_world`` in both foveal views, from posture ``qpos``."""
    point_world = np.asarray(point_world, float)
    if point_world.shape != (3,) or not np.isfinite(point_world).all():
        raise ValueError("the gaze point must be three finite coordinates")
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    ids = [model.joint(n).id for n in GAZE_JOINTS]
    adr = model.jnt_qposadr[ids]
    low, high = model.jnt_range[ids, 0], model.jnt_range[ids, 1]
    eyes = np.array([n.startswith(("Head_Tilt", "Cameras", "Eye")) for n in GAZE_JOINTS])

    def residuals(q: np.ndarray) -> np.ndarray:
        data.qpos[adr] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        out = []
        for camera in GAZE_CAMERAS:
            pose = robot.camera_pose_opencv(data, camera)
            p = pose[:3, :3].T @ (point_world - pose[:3, 3])
            out.extend(p[:2] / max(p[2], 1e-3))
        return np.concatenate([out, EYE_PULL * q[eyes]])

    start = np.clip(qpos[adr], low, high)
    solution = least_squares(residuals, start, bounds=(low, high), xtol=1e-10, ftol=1e-10)
    return dict(zip(GAZE_JOINTS, (float(v) for v in solution.x)))
