"""Robot model benchmark: physics and render speed, Pinocchio/MuJoCo agreement, servo tracking.

Figures (medians where timed):
* ``step_us``: one 2 ms physics step of the robot alone; ``realtime_factor`` = 2 ms / step.
* ``render_ms``: one 640×480 frame from an eye camera (software-friendly visual settings).
* ``fk_max_position_error_m`` / ``fk_max_rotation_error``: Pinocchio against MuJoCo over random
  configurations within the limits, hand frames, fingertips and cameras; ``pin_fk_us`` the time
  of one Pinocchio frame pose.
* ``arm_tracking``: the right arm follows a 1.5 s minimum-jerk move of four joints; the largest
  joint error during the move and the TCP error 0.5 s after it ends.
* ``finger_rise_s``: time for a free index J1 to reach 90 % of a 1 rad step (pressure lag + servo).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from collections.abc import Sequence  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from bench.common import median_time, parse_args, write_result  # noqa: E402
from services.robot_sim import kinematics, model as robot  # noqa: E402


def fk_agreement(m: mujoco.MjModel, samples: int, rng: np.random.Generator) -> dict[str, float]:
    pin_model, pin_data = kinematics.load_pinocchio_model(m)
    order = kinematics.JointOrder.between(m, pin_model)
    names = [*robot.CAMERAS] + [n for side in robot.SIDES for n in (robot.HAND_FRAME_SITES[side],
                                                                      *robot.FINGERTIP_SITES[side])]
    low, high = m.jnt_range[:, 0].copy(), m.jnt_range[:, 1].copy()
    free = ~m.jnt_limited.astype(bool)
    low[free], high[free] = -2.0, 2.0
    d = mujoco.MjData(m)
    worst_p = worst_r = 0.0
    for _ in range(samples):
        d.qpos[:] = rng.uniform(low, high)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)
        q = order.to_pinocchio(d.qpos)
        for name in names:
            pose = kinematics.frame_pose(pin_model, pin_data, q, name)
            if name in robot.CAMERAS:
                expected = robot.camera_pose_opencv(d, name)
            else:
                expected = np.eye(4)
                expected[:3, :3], expected[:3, 3] = d.site(name).xmat.reshape(3, 3), d.site(name).xpos
            worst_p = max(worst_p, float(np.abs(pose[:3, 3] - expected[:3, 3]).max()))
            worst_r = max(worst_r, float(np.abs(pose[:3, :3] - expected[:3, :3]).max()))
    q = order.to_pinocchio(d.qpos)
    fk_s = median_time(lambda: kinematics.frame_pose(pin_model, pin_data, q, "right_tcp"), repeats=5, inner=200)
    return {"fk_samples": samples, "fk_max_position_error_m": worst_p, "fk_max_rotation_error": worst_r,
            "pin_fk_us": round(fk_s * 1e6, 2)}


def arm_tracking(m: mujoco.MjModel) -> dict[str, float]:
    """Minimum-jerk move of four right-arm joints; servo errors during and after it."""
    d = mujoco.MjData(m)
    goal = {"Shoulder_1_R": -0.9, "Shoulder_2_R": 0.3, "Elbow_R": -0.5, "Underarm_R": 1.2}
    duration, dt = 1.5, m.opt.timestep
    ids = [m.actuator(n).id for n in goal]
    qadr = [m.joint(n).qposadr[0] for n in goal]
    target = np.array(list(goal.values()))
    worst = 0.0
    for k in range(int((duration + 0.5) / dt)):
        s = min(k * dt / duration, 1.0)
        d.ctrl[ids] = target * (10 * s**3 - 15 * s**4 + 6 * s**5)
        mujoco.mj_step(m, d)
        worst = max(worst, float(np.abs(d.qpos[qadr] - d.ctrl[ids]).max()))
    reached = d.site("right_tcp").xpos.copy()
    d_ref = mujoco.MjData(m)
    d_ref.qpos[qadr] = target
    mujoco.mj_kinematics(m, d_ref)
    return {"max_joint_error_during_move_rad": round(worst, 5),
            "tcp_error_after_move_mm": round(float(np.linalg.norm(reached - d_ref.site("right_tcp").xpos)) * 1e3, 3)}


def finger_rise(m: mujoco.MjModel) -> float:
    d = mujoco.MjData(m)
    d.ctrl[m.actuator("Index_R_J1").id] = 1.0
    while d.joint("Index_R_J1").qpos[0] < 0.9 and d.time < 2.0:
        mujoco.mj_step(m, d)
    return round(float(d.time), 3)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args("robot_model", argv, __doc__)
    rng = np.random.default_rng(args.seed)
    repeats, samples = (3, 20) if args.quick else (9, 300)
    m = robot.load_model()
    d = mujoco.MjData(m)
    step_s = median_time(lambda: mujoco.mj_step(m, d), repeats=repeats, inner=200)
    render_ms = {}
    width, height = robot.CAMERA_RESOLUTION
    with mujoco.Renderer(m, height, width) as renderer:
        for camera in robot.CAMERAS:
            def frame(camera=camera):
                renderer.update_scene(d, camera=camera)
                renderer.render()
            frame()
            render_ms[camera] = round(median_time(frame, repeats=repeats, inner=5) * 1e3, 3)
    figures = {
        "step_us": round(step_s * 1e6, 2),
        "realtime_factor": round(m.opt.timestep / step_s, 1),
        "render_ms": render_ms,
        **fk_agreement(m, samples, rng),
        "arm_tracking": arm_tracking(m),
        "finger_rise_s": finger_rise(m),
        "model": {"nq": m.nq, "nu": m.nu, "nbody": m.nbody, "ngeom": m.ngeom, "nsensor": m.nsensor},
    }
    path = write_result(args, "robot_model", figures)
    print(f"wrote {path}: {figures}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
