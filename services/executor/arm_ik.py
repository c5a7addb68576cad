"""Arm inverse kinematics with a posture term (thesis §7.3.3, Eq 7.1 and 7.7–7.8).

The hand pose target is reached by solving the bound-constrained least-squares problem
of Eq 7.8 with Levenberg–Marquardt-type trust-region steps (``scipy.optimize.least_squares``,
``method="trf"``, joint limits as bounds). The residual stacks, as Eq 7.7 does,

* the end-effector position error normalised by the arm's reach ``l_arm``,
* the orientation error (rotation vector of R_target^T R) normalised by π, and
* the deviation from a reference posture θ̃ normalised by N·π (the similarity term of
  Eq 7.1 that keeps the arm looking natural), with a small weight,

with the Jacobian from Pinocchio. The trust region damps the step near singularities.
As in the thesis's two stages (initial solution, then optimisation), the problem is solved
first with the posture term, which picks the natural one of the arm's many solutions, and
then again from there with the posture term nearly off, so the hand reaches the target
exactly while staying on that natural branch.
Poses are in the robot base frame (the platform frame); the kinematics come from the
same MJCF the simulator runs (:mod:`services.robot_sim.kinematics`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares

from services.robot_sim import model as robot_model
from services.robot_sim.kinematics import JointOrder, load_pinocchio_model

ARM_REACH_M = 0.62
"""Shoulder to TCP at full stretch (upper arm 0.311 m + forearm + hand flange, reference §1.4)."""

DEFAULT_POSTURE = {
    "Shoulder_1": 0.2,
    "Shoulder_2": -0.3,
    "Upperarm": 0.0,
    "Elbow": 0.6,
    "Underarm": 0.0,
    "Wrist_1": 0.0,
    "Wrist_2": 0.0,
}
"""Reference posture θ̃ (rad) of the posture term: elbow bent, upper arm slightly forward."""


@dataclass(frozen=True)
class IKResult:
    """An IK solution: the arm joint angles and how far the hand ends from the target."""

    joints: np.ndarray
    position_error_m: float
    orientation_error_rad: float
    iterations: int

    def reached(self, position_tol_m: float = 1e-3, orientation_tol_rad: float = 0.02) -> bool:
        return self.position_error_m <= position_tol_m and self.orientation_error_rad <= orientation_tol_rad


class ArmIK:
    """IK of one 7-DoF arm for a frame of the hand (default: the hand base frame site).

    ``include_hip`` adds the three hip joints to the chain (§8.5.1: "incorporate the hip rotation
    into the optimization procedure"); their reference posture is upright (0).
    """

    def __init__(
        self,
        side: str = "right",
        frame: str | None = None,
        posture_weight: float = 0.05,
        orientation_weight: float = 1.0,
        include_hip: bool = False,
    ):
        if side not in robot_model.SIDES:
            raise ValueError(f"side must be one of {robot_model.SIDES}, got {side!r}")
        self.side = side
        self.model, self.data = load_pinocchio_model()
        self.frame = frame or robot_model.HAND_FRAME_SITES[side]
        self.frame_id = self.model.getFrameId(self.frame)
        if self.frame_id >= self.model.nframes:
            raise KeyError(f"no frame {self.frame!r} in the robot model")
        hip = robot_model.HIP_JOINTS if include_hip else ()
        self.joint_names = tuple(hip) + tuple(robot_model.ARM_JOINTS[side])
        self.q_index = np.array([self.model.idx_qs[self.model.getJointId(n)] for n in self.joint_names])
        self.lower = self.model.lowerPositionLimit[self.q_index].copy()
        self.upper = self.model.upperPositionLimit[self.q_index].copy()
        code = "_R" if side == "right" else "_L"
        self.posture = np.clip(
            np.array([DEFAULT_POSTURE.get(n.removesuffix(code), 0.0) for n in self.joint_names]), self.lower, self.upper
        )
        self.posture_weight = posture_weight
        self.orientation_weight = orientation_weight
        self.order = JointOrder.between(robot_model.load_model(), self.model)

    def _pose(self, q: np.ndarray) -> pin.SE3:
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self.frame_id)

    def base_pose(self, q: np.ndarray) -> np.ndarray:
        """T_world_base (4×4): the platform frame in the world at configuration q."""
        pin.forwardKinematics(self.model, self.data, q)
        platform = self.model.getJointId(robot_model.PLATFORM_JOINTS[-1])
        return self.data.oMi[platform].homogeneous

    def hand_pose(self, q: np.ndarray) -> np.ndarray:
        """T_base_hand (4×4) of the IK frame at the full configuration q (Pinocchio order)."""
        return np.linalg.solve(self.base_pose(q), self._pose(q).homogeneous)

    def solve(
        self,
        q: np.ndarray,
        target: np.ndarray,
        posture: np.ndarray | None = None,
        max_iterations: int = 100,
        restarts: int = 4,
    ) -> IKResult:
        """Arm joints that bring the IK frame to ``target`` (T_base_frame, 4×4).

        ``q`` is the full current configuration (Pinocchio order): the other joints
        stay where they are and the arm joints are the initial guess (clipped into
        their limits). ``posture`` overrides the reference posture θ̃. If the target is
        not reached from there, the solver starts again from θ̃ and then from ``restarts``
        seeded random configurations within the limits, keeping the best.
        """
        target = np.asarray(target, dtype=float)
        if target.shape != (4, 4) or not np.isfinite(target).all():
            raise ValueError("target must be a finite 4×4 homogeneous transform")
        q = np.array(q, dtype=float)
        T_world_target = pin.SE3(self.base_pose(q) @ target)
        reference = self.posture if posture is None else np.asarray(posture, dtype=float)
        n = len(self.q_index)
        w_p, w_o = 1.0 / ARM_REACH_M, self.orientation_weight / np.pi
        w_q = self.posture_weight / (n * np.pi)

        def residual(x: np.ndarray, w_q: float) -> np.ndarray:
            q[self.q_index] = x
            pose = self._pose(q)
            error = pin.log6(T_world_target.actInv(pose))
            position = pose.translation - T_world_target.translation
            return np.concatenate([w_p * position, w_o * error.angular, w_q * (x - reference)])

        def jacobian(x: np.ndarray, w_q: float) -> np.ndarray:
            q[self.q_index] = x
            pose = self._pose(q)
            J = pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, pin.LOCAL_WORLD_ALIGNED)
            J = J[:, self.q_index]
            R_error = T_world_target.rotation.T @ pose.rotation
            J_log = pin.Jlog3(R_error) @ pose.rotation.T
            return np.vstack([w_p * J[:3], w_o * (J_log @ J[3:]), w_q * np.eye(n)])

        def refine(start: np.ndarray) -> tuple[np.ndarray, float, int]:
            x, evaluations = start, 0
            for posture_weight in (w_q, w_q * 1e-3):
                result = least_squares(
                    residual, x, jac=jacobian, bounds=(self.lower, self.upper), method="trf",
                    max_nfev=max_iterations, xtol=1e-12, ftol=1e-14, gtol=1e-12, args=(posture_weight,),
                )
                x, evaluations = result.x, evaluations + result.nfev
            pose_error = residual(x, 0.0)
            return x, float(np.linalg.norm(pose_error[:3]) / w_p + np.linalg.norm(pose_error[3:6]) / w_o), evaluations

        rng = np.random.default_rng(0)
        starts = [np.clip(q[self.q_index], self.lower, self.upper), reference]
        starts += [rng.uniform(self.lower, self.upper) for _ in range(restarts)]
        best, best_error, evaluations = None, np.inf, 0
        for start in starts:
            x, error, count = refine(start)
            evaluations += count
            if error < best_error:
                best, best_error = x, error
            if best_error < 1e-5:
                break
        solution = best
        q[self.q_index] = solution
        pose = self._pose(q)
        error = pin.log6(T_world_target.actInv(pose))
        return IKResult(
            joints=solution.copy(),
            position_error_m=float(np.linalg.norm(pose.translation - T_world_target.translation)),
            orientation_error_rad=float(np.linalg.norm(error.angular)),
            iterations=int(evaluations),
        )

    def track(self, q: np.ndarray, target: np.ndarray, iterations: int = 4, damping: float = 1e-3) -> IKResult:
        """A few damped least-squares steps from the arm joints in ``q`` towards ``target``.

        For following a moving target tick by tick from the previous solution (a warm start a
        few millimetres away): Δθ = Jᵀ(J Jᵀ + λ²I)⁻¹ e with the 6-D pose error e and the
        damping λ keeping the step finite near singularities, plus the posture term in the
        null space of J; the joints are clipped into their limits after each step.
        """
        q = np.array(q, dtype=float)
        T_world_target = pin.SE3(self.base_pose(q) @ np.asarray(target, float))
        x = np.clip(q[self.q_index], self.lower, self.upper)
        for _ in range(iterations):
            q[self.q_index] = x
            pose = self._pose(q)
            position = T_world_target.translation - pose.translation
            rotation = pin.log3(T_world_target.rotation @ pose.rotation.T)
            J = pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, pin.LOCAL_WORLD_ALIGNED)[:, self.q_index]
            e = np.concatenate([position, rotation])
            JJt = J @ J.T + damping**2 * np.eye(6)
            step = J.T @ np.linalg.solve(JJt, e)
            null = np.eye(len(x)) - J.T @ np.linalg.solve(JJt, J)
            step += null @ (0.05 * (self.posture - x))
            x = np.clip(x + step, self.lower, self.upper)
        q[self.q_index] = x
        pose = self._pose(q)
        error = pin.log6(T_world_target.actInv(pose))
        return IKResult(joints=x, position_error_m=float(np.linalg.norm(pose.translation - T_world_target.translation)),
                        orientation_error_rad=float(np.linalg.norm(error.angular)), iterations=iterations)
