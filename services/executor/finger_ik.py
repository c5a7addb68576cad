"""Geometric finger inverse kinematics of the ARMAR-IIIb hand (thesis §7.3.2).

Every digit of the hand is a planar chain: two parallel flexion joints (J0, J1), and for
the four fingers the palm joint, whose axis is parallel to theirs. Following §7.3.2 the
fingertip targets of the VSG are mapped to the 8 hand actuators in two passes:

1. each finger's three-joint chain (palm, J0, J1) is solved with equal inner angles (the
   "trapezoid with equal inner angles": one angle θ for all three joints, chosen to bring
   the tip closest to its target);
2. the shared palm joint is fixed at the mean of those angles and every finger is solved
   again as a two-link chain (law of cosines in the finger's plane); the thumb, which sits
   on the fixed palm part, is a two-link chain from the start.

The mean of pass 1 is a good but not an exact palm angle when the targets came from a
hand whose palm was elsewhere; a third step therefore searches the palm angle (nested grids
of palm angles, pass 2 vectorised over each grid) for the smallest summed tip error of the
grasping fingers, so that reachable targets are reproduced exactly.

Every pass is closed form or a table look-up: the two-link chains by the law of cosines, the
one-parameter chains (equal angles in pass 1, the coupled ring/pinkie) from tip tables made
once per hand, refined by a parabola; a solve costs well under a millisecond.

The ring and pinkie share one actuator that drives all four of their joints one to one
(the model's coupling), so their common angle minimises the summed distance of both tips
to their targets. Targets are projected onto each finger's plane (the hand has no
ab/adduction) and joint angles are clipped to the joint limits.

All geometry (joint anchors, axes, tip points, limits) is read from the MuJoCo model at the
zero pose and expressed in the hand frame site (``{side}_hand_frame``), in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from services.robot_sim import model as robot_model

DIGITS = robot_model.DIGITS
REACHED_M2 = (0.2e-3) ** 2
"""Summed squared tip error (m²) below which the palm angle of pass 1 is kept as it is."""
TABLE_POINTS = 257
"""Tabulated angles of the one-parameter chains (equal angles, coupled ring/pinkie): about
0.006 rad apart over their range, refined between samples by a parabola."""
PALM_GRIDS = (25, 9, 9)
"""Palm angles of the nested grids of step 3 (the first over the range, then around the best)."""


@dataclass(frozen=True)
class PlanarChain:
    """A digit's joints in its own plane: origin at the first joint, angles about ``axis``."""

    origin: np.ndarray
    """First joint anchor in the hand frame (m)."""
    e1: np.ndarray
    e2: np.ndarray
    axis: np.ndarray
    lengths: np.ndarray
    """Link lengths from each joint to the next joint (the last: to the tip), m."""
    offsets: np.ndarray
    """Zero-pose angle of each link in the plane (rad)."""
    lower: np.ndarray
    upper: np.ndarray

    def to_plane(self, points: np.ndarray) -> np.ndarray:
        """Hand-frame points → plane coordinates (the component along the axis is dropped)."""
        d = np.asarray(points) - self.origin
        return np.stack([d @ self.e1, d @ self.e2], axis=-1)

    def tip(self, angles: np.ndarray) -> np.ndarray:
        """Planar forward kinematics: the tip (..., 2) in plane coordinates for joint ``angles`` (..., n)."""
        cumulative = np.cumsum(angles, axis=-1) + self.offsets
        return np.stack(
            [np.sum(self.lengths * np.cos(cumulative), axis=-1), np.sum(self.lengths * np.sin(cumulative), axis=-1)],
            axis=-1,
        )

    def equal_angle_tip(self, theta: np.ndarray) -> np.ndarray:
        """Tips (N, 2) with every joint of the chain at the same angle, for angles ``theta`` (N,)."""
        return self.tip(np.repeat(np.asarray(theta, dtype=float)[:, None], len(self.lengths), axis=1))


def _equal_angle_table(chain: PlanarChain) -> tuple[np.ndarray, np.ndarray]:
    """(θ (G,), tips (G, 2)): the chain's tip with all joints at θ, over the common range."""
    thetas = np.linspace(float(np.max(chain.lower)), float(np.min(chain.upper)), TABLE_POINTS)
    return thetas, chain.equal_angle_tip(thetas)


def _coupled_table(ring: PlanarChain, pinkie: PlanarChain) -> tuple[np.ndarray, ...]:
    """(θ, ring tips, pinkie tips, summed squared tip norms) with J0 = J1 = θ for both digits."""
    lo = max(float(np.max(c.lower)) for c in (ring, pinkie))
    hi = min(float(np.min(c.upper)) for c in (ring, pinkie))
    thetas = np.linspace(lo, hi, TABLE_POINTS)
    both = np.stack([thetas, thetas], axis=-1)
    ring_tips, pinkie_tips = ring.tip(both), pinkie.tip(both)
    return thetas, ring_tips, pinkie_tips, np.sum(ring_tips ** 2, axis=1) + np.sum(pinkie_tips ** 2, axis=1)


def two_link(targets: np.ndarray, l1: float, l2: float, offset1: float, offset2: float,
             lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Law-of-cosines IK of planar two-link chains whose links sit at ``offset1/2`` at zero.

    ``targets`` (..., 2) in the chain's plane; returns the angles (..., 2). Of the two elbow
    solutions the one inside the joint limits (else the closer one) is returned, clipped to
    the limits. An unreachable target gives the stretched or folded chain pointing at it.
    """
    targets = np.asarray(targets, dtype=float)
    r = np.hypot(targets[..., 0], targets[..., 1])
    cos_beta = np.clip((r * r - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0)
    candidates, violations = [], []
    for beta in (np.arccos(cos_beta), -np.arccos(cos_beta)):
        theta0 = (np.arctan2(targets[..., 1], targets[..., 0])
                  - np.arctan2(l2 * np.sin(beta), l1 + l2 * np.cos(beta)) - offset1)
        theta1 = beta - (offset2 - offset1)
        angles = (np.stack([theta0, theta1], axis=-1) + np.pi) % (2 * np.pi) - np.pi
        candidates.append(angles)
        violations.append(np.sum(np.maximum(lower - angles, 0) + np.maximum(angles - upper, 0), axis=-1))
    best = np.where((violations[0] <= violations[1])[..., None], candidates[0], candidates[1])
    return np.clip(best, lower, upper)


class HandIK:
    """Fingertip targets (hand frame, m) → the 8 hand actuator targets of one hand."""

    def __init__(self, mj_model: mujoco.MjModel | None = None, side: str = "right",
                 palm_range: tuple[float, float] | None = None):
        """``palm_range`` narrows the palm joint's range for the IK (rad; default: the model's)."""
        if side not in robot_model.SIDES:
            raise ValueError(f"side must be one of {robot_model.SIDES}, got {side!r}")
        self.side = side
        model = robot_model.load_model() if mj_model is None else mj_model
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        frame = model.site(robot_model.HAND_FRAME_SITES[side]).id
        R, p = data.site_xmat[frame].reshape(3, 3), data.site_xpos[frame]

        def in_hand(point: np.ndarray) -> np.ndarray:
            return R.T @ (point - p)

        self._model, self._data, self._frame = model, mujoco.MjData(model), frame
        code = "R" if side == "right" else "L"
        palm = model.joint(f"Hand_Palm_2_{code}")
        self.palm_anchor = in_hand(data.xanchor[palm.id])
        self.palm_axis = R.T @ data.xaxis[palm.id]
        self.palm_axis /= np.linalg.norm(self.palm_axis)
        self.palm_range = model.jnt_range[palm.id].copy()
        if palm_range is not None:
            self.palm_range = np.clip(np.asarray(palm_range, float), *self.palm_range)
        self.tips = np.array([in_hand(data.site_xpos[model.site(s).id]) for s in robot_model.FINGERTIP_SITES[side]])
        self.chains: dict[str, PlanarChain] = {}
        self.palm_chains: dict[str, PlanarChain] = {}
        for i, digit in enumerate(DIGITS):
            joints = [model.joint(f"{digit.capitalize()}_{code}_J{k}") for k in (0, 1)]
            anchors = [in_hand(data.xanchor[j.id]) for j in joints]
            axis = R.T @ data.xaxis[joints[0].id]
            ranges = np.array([model.jnt_range[j.id] for j in joints])
            self.chains[digit] = self._chain(anchors + [self.tips[i]], axis, ranges)
            if digit != "thumb":
                palm_ranges = np.vstack([self.palm_range, ranges])
                self.palm_chains[digit] = self._chain([self.palm_anchor] + anchors + [self.tips[i]], axis, palm_ranges)
        self._equal_tables = {d: _equal_angle_table(c) for d, c in self.palm_chains.items()}
        self._coupled_table = _coupled_table(self.chains["ring"], self.chains["pinkie"])
        pair = [self.chains["index"], self.chains["middle"]]
        self._index_middle = (np.array([c.lengths for c in pair]), np.array([c.offsets for c in pair]),
                              np.array([c.lower for c in pair]), np.array([c.upper for c in pair]))

    def fingertips(self, actuators: dict[str, float]) -> np.ndarray:
        """Forward kinematics: the fingertip sites (5×3, hand frame, m) for actuator targets."""
        data, model = self._data, self._model
        data.qpos[:] = 0.0
        for joint, angle in robot_model.hand_joint_angles(self.side, actuators).items():
            data.qpos[model.jnt_qposadr[model.joint(joint).id]] = angle
        mujoco.mj_kinematics(model, data)
        R, p = data.site_xmat[self._frame].reshape(3, 3), data.site_xpos[self._frame]
        tips = data.site_xpos[[model.site(s).id for s in robot_model.FINGERTIP_SITES[self.side]]]
        return (tips - p) @ R

    @staticmethod
    def _chain(points: list[np.ndarray], axis: np.ndarray, ranges: np.ndarray) -> PlanarChain:
        axis = axis / np.linalg.norm(axis)
        origin = points[0]
        first = points[1] - origin
        e1 = first - (first @ axis) * axis
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(axis, e1)
        planar = [np.array([(q - origin) @ e1, (q - origin) @ e2]) for q in points]
        links = np.diff(np.array(planar), axis=0)
        return PlanarChain(
            origin=origin, e1=e1, e2=e2, axis=axis,
            lengths=np.linalg.norm(links, axis=1),
            offsets=np.arctan2(links[:, 1], links[:, 0]),
            lower=ranges[:, 0].copy(), upper=ranges[:, 1].copy(),
        )

    def _equal_angle(self, digit: str, target: np.ndarray) -> float:
        """Pass 1: the one angle θ for the palm joint and both finger joints that brings the tip
        closest to ``target``: the nearest tabulated equal-angle tip, refined by a parabola."""
        thetas, tips = self._equal_tables[digit]
        cost = np.sum((tips - self.palm_chains[digit].to_plane(target)) ** 2, axis=-1)
        return float(_parabolic_argmin(thetas, cost[None])[0])

    def solve(
        self, fingertips: np.ndarray, involved: np.ndarray | None = None, palm_hint: float | None = None
    ) -> dict[str, float]:
        """Actuator targets (rad) by actuator name for fingertip targets (5×3, hand frame).

        ``involved`` (5 bools) limits the palm mean of pass 1 and the palm refinement to the
        fingers that grasp; by default all four fingers take part. ``palm_hint`` (the previous
        control tick's palm angle) narrows the palm search of step 3 to ±0.1 rad around it.
        """
        fingertips = np.asarray(fingertips, dtype=float)
        if fingertips.shape != (5, 3) or not np.isfinite(fingertips).all():
            raise ValueError("fingertips must be a finite 5×3 array (thumb … pinkie, hand frame, m)")
        mask = np.ones(5, bool) if involved is None else np.asarray(involved, bool)
        fingers = [d for i, d in enumerate(DIGITS) if d != "thumb" and mask[i]] or list(DIGITS[1:])
        mean_palm = np.mean([self._equal_angle(d, fingertips[DIGITS.index(d)]) for d in fingers])
        palm = self._refine_palm(fingertips, float(np.clip(mean_palm, *self.palm_range)), fingers, palm_hint)
        goals = self._plane_goals(fingertips, np.array([palm]))
        angles = {d: self._two_link(d, goals[d])[0] for d in ("index", "middle")}
        angles["thumb"] = self._two_link("thumb", self.chains["thumb"].to_plane(fingertips[0])[None])[0]
        ring_pinkie = float(self._coupled(goals["ring"], goals["pinkie"])[0])
        code = "R" if self.side == "right" else "L"
        return {
            f"Thumb_{code}_J0": float(angles["thumb"][0]), f"Thumb_{code}_J1": float(angles["thumb"][1]),
            f"Index_{code}_J0": float(angles["index"][0]), f"Index_{code}_J1": float(angles["index"][1]),
            f"Middle_{code}_J0": float(angles["middle"][0]), f"Middle_{code}_J1": float(angles["middle"][1]),
            f"Ring_Pinkie_{code}": ring_pinkie,
            f"Hand_Palm_2_{code}": palm,
        }

    def _two_link(self, digit: str, goals: np.ndarray) -> np.ndarray:
        """Pass 2 (closed form): the two-link IK of one digit for plane goals (M, 2) → angles (M, 2)."""
        chain = self.chains[digit]
        return two_link(goals, *chain.lengths, *chain.offsets, chain.lower, chain.upper)

    def _plane_goals(self, fingertips: np.ndarray, palms: np.ndarray) -> dict[str, np.ndarray]:
        """The four fingers' targets in their planes (M, 2) for each palm angle (M,): the palm
        rotation undone (Rodrigues for R(−θ) about the palm axis), then projected."""
        v = fingertips[1:] - self.palm_anchor
        k = self.palm_axis
        c, s = np.cos(palms)[:, None, None], np.sin(palms)[:, None, None]
        local = v * c - np.cross(k, v) * s + np.outer(v @ k, k) * (1 - c) + self.palm_anchor
        return {d: self.chains[d].to_plane(local[:, i]) for i, d in enumerate(DIGITS[1:])}

    def _tip_errors(self, fingertips: np.ndarray, palms: np.ndarray, fingers: list[str]) -> np.ndarray:
        """Summed squared tip error (m², shape (M,)) of ``fingers`` after pass 2, per palm angle
        (index and middle solved in one broadcast two-link call, ring/pinkie from its table)."""
        goals = self._plane_goals(fingertips, palms)
        pair = np.stack([goals["index"], goals["middle"]], axis=1)
        lengths, offsets, lower, upper = self._index_middle
        angles = two_link(pair, lengths[:, 0], lengths[:, 1], offsets[:, 0], offsets[:, 1], lower, upper)
        cumulative = np.cumsum(angles, axis=-1) + offsets
        tips = np.stack([np.sum(lengths * np.cos(cumulative), axis=-1), np.sum(lengths * np.sin(cumulative), axis=-1)],
                        axis=-1)
        weights = np.array([digit in fingers for digit in ("index", "middle")], float)
        error = np.sum((tips - pair) ** 2, axis=-1) @ weights
        if "ring" in fingers or "pinkie" in fingers:
            error += self._coupled(goals["ring"], goals["pinkie"], cost=True)
        return error

    def _refine_palm(self, fingertips: np.ndarray, start: float, fingers: list[str], hint: float | None) -> float:
        """Step 3: the palm angle with the smallest tip error, by nested grids over the palm range
        (or ±0.1 rad around ``hint``), every grid evaluated at once."""
        best_cost = float(self._tip_errors(fingertips, np.array([start]), fingers)[0])
        if best_cost < REACHED_M2:
            return start
        lo, hi = self.palm_range
        if hint is not None:
            lo, hi = max(lo, hint - 0.1), min(hi, hint + 0.1)
        best_palm = start
        for points in PALM_GRIDS:
            grid = np.linspace(lo, hi, points)
            costs = self._tip_errors(fingertips, grid, fingers)
            k = int(np.argmin(costs))
            if costs[k] < best_cost:
                best_palm, best_cost = float(grid[k]), float(costs[k])
            lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
        return best_palm

    def _coupled(self, ring: np.ndarray, pinkie: np.ndarray, cost: bool = False) -> np.ndarray:
        """The common angle of ring and pinkie J0 = J1 (one actuator) closest to both plane goals
        (M, 2), one per palm angle (M,): the tabulated coupled tips, refined by a parabola.
        With ``cost``, the summed squared tip error (m²) of the best tabulated angle instead."""
        thetas, ring_tips, pinkie_tips, norms = self._coupled_table
        costs = norms - 2 * (ring @ ring_tips.T + pinkie @ pinkie_tips.T) + (
            np.sum(ring * ring, axis=1) + np.sum(pinkie * pinkie, axis=1))[:, None]
        if cost:
            return np.maximum(costs.min(axis=1), 0.0)
        return _parabolic_argmin(thetas, costs)


def _parabolic_argmin(thetas: np.ndarray, costs: np.ndarray) -> np.ndarray:
    """Row-wise minimiser of ``costs`` (M, G) sampled at the evenly spaced ``thetas`` (G,): the
    best sample moved to the vertex of the parabola through it and its neighbours (M,)."""
    rows = np.arange(len(costs))
    k = np.argmin(costs, axis=1)
    inner = np.clip(k, 1, len(thetas) - 2)
    left, mid, right = costs[rows, inner - 1], costs[rows, inner], costs[rows, inner + 1]
    curvature = left - 2 * mid + right
    step = thetas[1] - thetas[0]
    shift = np.where(curvature > 0, 0.5 * (left - right) / np.where(curvature > 0, curvature, 1.0), 0.0)
    vertex = thetas[inner] + np.clip(shift, -1.0, 1.0) * step
    return np.where(k == inner, vertex, thetas[k])
