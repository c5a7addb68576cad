"""Dynamic Movement Primitives for the hand approach (thesis §4.4.1, Eq 4.27-4.30).

``DMP`` is the discrete transformation system of Eq 4.27/4.28 for D position coordinates,
``QuaternionDMP`` its orientation counterpart on unit quaternions (Ude et al. 2014; the thesis's
Euler angles wrap at +-180 deg, quaternions do not).  Both share the canonical system of Eq 4.30,
tau s' = -alpha s, and the Gaussian-basis forcing term of Eq 4.29,

    f(s) = sum_i w_i psi_i(s) s / sum_i psi_i(s),  psi_i(s) = exp(-h_i (s - c_i)^2),

with h_i = 1 / (2 sigma_i).  The weights are a plain array (``weights``, shape (D, n_basis)) with
the basis ``centres`` and ``widths`` (h_i) exposed, so any learner can set them: ``fit`` does the
locally weighted regression (LWR) of Schaal et al. from one demonstration; the estimator's RFWR
writes its own weights into the same object.

Position DMP:   tau v' = K (g - x) - D v + f(s),  tau x' = v                 (Eq 4.27, 4.28)
Quaternion DMP: tau eta' = K 2 log(g * conj(q)) - D eta + f(s),  tau q' = 1/2 eta * q

K and D default to K = 156.25, D = 2 sqrt(K) = 25 (critically damped, as the thesis demands).
The forcing term carries no (g - x0) amplitude factor, exactly as Eq 4.29 is printed.
Quaternions are (w, x, y, z) arrays.  Time in seconds; ``duration`` is tau.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

DEFAULT_STIFFNESS = 156.25
#: alpha of the canonical system: the phase falls to exp(-alpha) ~ 0.01 at t = tau.
DEFAULT_ALPHA = -math.log(0.01)
#: Below this start-to-goal displacement (m, or rad for orientation) a movement has no direction.
MIN_RETARGET_DISPLACEMENT = 1e-3


# --------------------------------------------------------------------------- canonical system


@dataclass(frozen=True)
class CanonicalSystem:
    """tau s' = -alpha s (Eq 4.30) with s(0) = 1."""

    alpha: float = DEFAULT_ALPHA

    def __post_init__(self) -> None:
        if not (math.isfinite(self.alpha) and self.alpha > 0):
            raise ValueError(f"alpha must be a positive finite number, got {self.alpha!r}")

    def phase(self, t: np.ndarray | float, tau: float) -> np.ndarray:
        """s(t) = exp(-alpha t / tau)."""
        return np.exp(-self.alpha * np.asarray(t, dtype=float) / tau)

    def time(self, s: np.ndarray | float, tau: float) -> np.ndarray:
        """Inverse of ``phase``: the time t at which the unperturbed phase equals s."""
        return -tau * np.log(np.maximum(np.asarray(s, dtype=float), 1e-300)) / self.alpha


def default_basis(n_basis: int, alpha: float = DEFAULT_ALPHA) -> tuple[np.ndarray, np.ndarray]:
    """Centres evenly spaced in time (c_i = exp(-alpha i / (n-1))) and widths h_i = 8 / gap_i^2
    from the spacing to the next centre, so neighbouring Gaussians cross at exp(-2) of their
    peak: LWR fits each local model on its own, and it fits better with this moderate
    overlap than with the wide overlap that a global regression prefers."""
    if not isinstance(n_basis, (int, np.integer)) or n_basis < 2:
        raise ValueError(f"n_basis must be an integer >= 2, got {n_basis!r}")
    centres = np.exp(-alpha * np.linspace(0.0, 1.0, n_basis))
    gaps = np.abs(np.diff(centres))
    gaps = np.append(gaps, gaps[-1])
    widths = 8.0 / gaps**2
    return centres, widths


def basis_features(s: np.ndarray | float, centres: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Normalised, phase-weighted basis psi_i(s) s / sum_j psi_j(s) of Eq 4.29; shape (..., n)."""
    s = np.asarray(s, dtype=float)[..., None]
    psi = np.exp(-widths * (s - centres) ** 2)
    return psi * s / np.maximum(psi.sum(axis=-1, keepdims=True), 1e-300)


def lwr_weights(
    s: np.ndarray, targets: np.ndarray, centres: np.ndarray, widths: np.ndarray
) -> np.ndarray:
    """Locally weighted regression of the forcing targets (T, D) on the phase s (T,).

    Each basis i is a local linear model f = w_i s weighted by psi_i:
    w_i = sum_t psi_i(s_t) s_t f_t / sum_t psi_i(s_t) s_t^2.  Returns (D, n_basis).
    """
    psi = np.exp(-widths * (s[:, None] - centres) ** 2)  # (T, n)
    num = np.einsum("tn,t,td->dn", psi, s, targets)
    den = np.einsum("tn,t->n", psi, s * s)
    return num / np.maximum(den, 1e-300)


def finite_array(value: np.ndarray, shape: tuple[int, ...], name: str) -> np.ndarray:
    """``value`` as a float array of exactly ``shape`` with finite entries; ValueError otherwise."""
    arr = np.array(value, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return arr


def _check_trajectory(times: np.ndarray, values: np.ndarray, width: int, name: str) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(times, dtype=float)
    y = np.asarray(values, dtype=float)
    if t.ndim != 1 or t.size < 3 or y.shape != (t.size, width):
        raise ValueError(f"{name}: expected times (T,) with T >= 3 and values ({t.size}, {width}), got {t.shape} and {y.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise ValueError(f"{name}: contains NaN or infinite values")
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"{name}: times must increase strictly")
    return t - t[0], y


class _ForcingTerm(ABC):
    """Shared parameters of the forcing term (Eq 4.29) and the transformation gains."""

    def __init__(
        self,
        n_dims: int,
        n_basis: int,
        *,
        alpha: float,
        stiffness: float,
        damping: float | None,
        weights: np.ndarray | None,
        centres: np.ndarray | None,
        widths: np.ndarray | None,
        duration: float,
    ) -> None:
        self.canonical = CanonicalSystem(alpha)
        if centres is None or widths is None:
            c, h = default_basis(n_basis, alpha)
            centres = c if centres is None else centres
            widths = h if widths is None else widths
        self.centres = finite_array(centres, (n_basis,), "centres")
        self.widths = finite_array(widths, (n_basis,), "widths")
        if np.any(self.widths <= 0):
            raise ValueError("widths must be positive")
        self.weights = (
            np.zeros((n_dims, n_basis)) if weights is None else finite_array(weights, (n_dims, n_basis), "weights")
        )
        if not (math.isfinite(stiffness) and stiffness > 0):
            raise ValueError(f"stiffness must be positive, got {stiffness!r}")
        self.stiffness = float(stiffness)
        self.damping = 2.0 * math.sqrt(self.stiffness) if damping is None else float(damping)
        if not (math.isfinite(self.damping) and self.damping > 0):
            raise ValueError(f"damping must be positive, got {damping!r}")
        self.duration = duration

    @property
    def duration(self) -> float:
        """Temporal scaling factor tau (s): the movement takes about tau seconds."""
        return self._duration

    @duration.setter
    def duration(self, value: float) -> None:
        value = float(value)
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"duration must be a positive finite number, got {value!r}")
        self._duration = value

    @property
    def alpha(self) -> float:
        return self.canonical.alpha

    @property
    def n_basis(self) -> int:
        return self.centres.size

    def forcing(self, s: np.ndarray | float) -> np.ndarray:
        """f(s) of Eq 4.29, shape (..., D)."""
        return basis_features(s, self.centres, self.widths) @ self.weights.T

    @abstractmethod
    def displacement(self) -> np.ndarray:
        """The movement from start to goal: g - x0 (position), 2 log(g * conj(q0)) (orientation)."""

    def retarget(self, start: np.ndarray, goal: np.ndarray) -> None:
        """Move the learned movement to a new start and goal, keeping its shape about the line
        from start to goal.

        Eq 4.29 as printed has no amplitude factor, so a forcing term learned from a human's
        0.3 m reach from one side replays the same absolute excursion (in base axes) on a robot
        approach of a few centimetres from another side. Here the forcing term turns with the
        movement and scales with it, f' = s R f (W' = s R W), R the smallest rotation taking the
        learned displacement onto the new one and s the ratio of their lengths: the (g - x0)
        scaling of Ijspeert et al. (2013) made rotation invariant. For a position DMP the new
        movement is exactly the learned one moved by that similarity transform; for a quaternion
        DMP it is so to first order in the rotation. A learned displacement under 1 mm (or
        1 mrad) has no direction to turn with; its forcing term stays as learned. A new one under
        that gives the plain point attractor (no forcing).
        """
        learned = self.displacement()
        self.set_start(start)
        self.set_goal(goal)
        if learned.shape != (3,):
            raise ValueError(f"retarget needs a 3-D movement, this DMP has {learned.size} dimensions")
        new = self.displacement()
        learned_length, new_length = float(np.linalg.norm(learned)), float(np.linalg.norm(new))
        if learned_length < MIN_RETARGET_DISPLACEMENT:
            return
        if new_length < MIN_RETARGET_DISPLACEMENT:
            self.weights = np.zeros_like(self.weights)
            return
        rotation, _ = Rotation.align_vectors(new[None, :], learned[None, :])
        self.weights = (new_length / learned_length) * rotation.as_matrix() @ self.weights

    def to_dict(self) -> dict:
        """Plain-JSON representation; ``from_dict`` of the same class rebuilds it."""
        return {
            "kind": self.KIND, "weights": self.weights.tolist(), "centres": self.centres.tolist(),
            "widths": self.widths.tolist(), "alpha": self.alpha, "stiffness": self.stiffness,
            "damping": self.damping, "start": self.start.tolist(), "goal": self.goal.tolist(),
            "duration": self.duration,
        }

    @classmethod
    def from_dict(cls, data: dict):
        if not isinstance(data, dict) or data.get("kind") != cls.KIND:
            raise ValueError(f"not a {cls.KIND} DMP: {str(data)[:80]}")
        try:
            weights = np.array(data["weights"], dtype=float)
            return cls._build(weights, {k: data[k] for k in (
                "centres", "widths", "alpha", "stiffness", "damping", "start", "goal", "duration")})
        except (KeyError, TypeError, IndexError) as exc:
            raise ValueError(f"{cls.KIND} DMP: missing or malformed field ({exc})") from None


class DMP(_ForcingTerm):
    """Discrete position DMP (Eq 4.27-4.30) for ``n_dims`` coordinates.

    ``start`` and ``goal`` (D,) and ``duration`` (tau, s) can be changed at any time; ``weights``
    (D, n_basis) is the forcing term, set by ``fit`` (LWR) or from outside.
    """

    KIND = "position"

    @classmethod
    def _build(cls, weights: np.ndarray, fields: dict) -> "DMP":
        if weights.ndim != 2:
            raise ValueError("weights must be a (D, n_basis) array")
        return cls(weights.shape[0], weights.shape[1], weights=weights, **fields)

    def __init__(
        self,
        n_dims: int,
        n_basis: int = 10,
        *,
        alpha: float = DEFAULT_ALPHA,
        stiffness: float = DEFAULT_STIFFNESS,
        damping: float | None = None,
        weights: np.ndarray | None = None,
        centres: np.ndarray | None = None,
        widths: np.ndarray | None = None,
        start: np.ndarray | None = None,
        goal: np.ndarray | None = None,
        duration: float = 1.0,
    ) -> None:
        if not isinstance(n_dims, (int, np.integer)) or n_dims < 1:
            raise ValueError(f"n_dims must be a positive integer, got {n_dims!r}")
        super().__init__(n_dims, n_basis, alpha=alpha, stiffness=stiffness, damping=damping,
                         weights=weights, centres=centres, widths=widths, duration=duration)
        self.n_dims = int(n_dims)
        self.start = np.zeros(n_dims) if start is None else finite_array(start, (n_dims,), "start")
        self.goal = np.zeros(n_dims) if goal is None else finite_array(goal, (n_dims,), "goal")

    def set_goal(self, goal: np.ndarray) -> None:
        self.goal = finite_array(goal, (self.n_dims,), "goal")

    def set_start(self, start: np.ndarray) -> None:
        self.start = finite_array(start, (self.n_dims,), "start")

    def displacement(self) -> np.ndarray:
        """g - x0 (m)."""
        return self.goal - self.start

    def acceleration(self, x: np.ndarray, v: np.ndarray, s: float) -> np.ndarray:
        """d v / dt = (K (g - x) - D v + f(s)) / tau with v = tau x' (Eq 4.27)."""
        return (self.stiffness * (self.goal - x) - self.damping * v + self.forcing(s)) / self.duration

    def fit(self, times: np.ndarray, positions: np.ndarray) -> "DMP":
        """Learn start, goal, duration and weights from one demonstration by LWR.

        The demonstration (T samples, zero velocity at both ends assumed as in §7.5) fixes
        tau = its duration, x0 and g = its first and last samples; the forcing targets are
        f_t = tau^2 x''_t - K (g - x_t) + D tau x'_t (Eq 4.27 solved for f).
        """
        t, y = _check_trajectory(times, positions, self.n_dims, "demonstration")
        tau = float(t[-1])
        xd = np.gradient(y, t, axis=0)
        xdd = np.gradient(xd, t, axis=0)
        self.duration = tau
        self.start, self.goal = y[0].copy(), y[-1].copy()
        s = self.canonical.phase(t, tau)
        targets = tau * tau * xdd - self.stiffness * (self.goal - y) + self.damping * tau * xd
        self.weights = lwr_weights(s, targets, self.centres, self.widths)
        return self

    def rollout(
        self, dt: float, duration: float | None = None, external: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Integrate from ``start`` at rest with fixed-step RK4; returns (times, positions).

        ``duration`` is the simulated time (default tau); ``external`` (n_steps, D) is an extra
        acceleration (m/s^2) held constant during each step.
        """
        from grasp.integrate import rk4_step

        end = self.duration if duration is None else duration
        n = int(round(end / dt))
        if external is not None:
            external = finite_array(external, (n, self.n_dims), "external")
        state = np.concatenate([[1.0], self.start, np.zeros(self.n_dims)])
        out = np.empty((n + 1, self.n_dims))
        out[0] = self.start
        d, tau, alpha = self.n_dims, self.duration, self.alpha
        push = np.zeros(d)

        def derivative(_t: float, y: np.ndarray) -> np.ndarray:
            s, x, v = y[0], y[1 : 1 + d], y[1 + d :]
            return np.concatenate([[-alpha * s / tau], v / tau, self.acceleration(x, v, s) + tau * push])

        for k in range(n):
            if external is not None:
                push = external[k]
            state = rk4_step(derivative, k * dt, state, dt)
            out[k + 1] = state[1 : 1 + d]
        return dt * np.arange(n + 1), out


# --------------------------------------------------------------------------- quaternions


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (w, x, y, z) quaternions, broadcasting over leading dimensions."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=float), -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_log(q: np.ndarray) -> np.ndarray:
    """Logarithmic map of a unit quaternion to a 3-vector u with q = exp(u) (half the rotation
    vector), taking the shorter of q and -q so the rotation angle is at most pi."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    nv = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = np.arctan2(nv, q[..., :1])
    return np.where(nv > 1e-12, v * angle / np.maximum(nv, 1e-300), v)


def quat_exp(u: np.ndarray) -> np.ndarray:
    """Exponential map of a 3-vector u to the unit quaternion (cos|u|, sin|u| u/|u|)."""
    u = np.asarray(u, dtype=float)
    n = np.linalg.norm(u, axis=-1, keepdims=True)
    sinc = np.where(n > 1e-12, np.sin(n) / np.maximum(n, 1e-300), 1.0 - n * n / 6.0)
    return np.concatenate([np.cos(n), u * sinc], axis=-1)


def quat_error(goal: np.ndarray, q: np.ndarray) -> np.ndarray:
    """2 log(g * conj(q)): the rotation vector from q to g (shortest way)."""
    return 2.0 * quat_log(quat_multiply(goal, quat_conjugate(q)))


def _unit_quaternion(q: np.ndarray, name: str) -> np.ndarray:
    q = finite_array(q, (4,), name)
    n = np.linalg.norm(q)
    if n < 1e-9:
        raise ValueError(f"{name}: zero quaternion")
    return q / n


class QuaternionDMP(_ForcingTerm):
    """Orientation DMP on unit quaternions (w, x, y, z) after Ude et al. (2014).

    tau eta' = K 2 log(g * conj(q)) - D eta + f(s),  tau q' = 1/2 eta * q  (eta = tau omega).
    """

    n_dims = 3
    KIND = "quaternion"

    @classmethod
    def _build(cls, weights: np.ndarray, fields: dict) -> "QuaternionDMP":
        if weights.ndim != 2:
            raise ValueError("weights must be a (3, n_basis) array")
        return cls(weights.shape[1], weights=weights, **fields)

    def __init__(
        self,
        n_basis: int = 10,
        *,
        alpha: float = DEFAULT_ALPHA,
        stiffness: float = DEFAULT_STIFFNESS,
        damping: float | None = None,
        weights: np.ndarray | None = None,
        centres: np.ndarray | None = None,
        widths: np.ndarray | None = None,
        start: np.ndarray | None = None,
        goal: np.ndarray | None = None,
        duration: float = 1.0,
    ) -> None:
        super().__init__(3, n_basis, alpha=alpha, stiffness=stiffness, damping=damping,
                         weights=weights, centres=centres, widths=widths, duration=duration)
        identity = np.array([1.0, 0.0, 0.0, 0.0])
        self.start = identity if start is None else _unit_quaternion(start, "start")
        self.goal = identity if goal is None else _unit_quaternion(goal, "goal")

    def set_goal(self, goal: np.ndarray) -> None:
        self.goal = _unit_quaternion(goal, "goal")

    def set_start(self, start: np.ndarray) -> None:
        self.start = _unit_quaternion(start, "start")

    def displacement(self) -> np.ndarray:
        """2 log(g * conj(q0)): the rotation vector from start to goal (rad)."""
        return quat_error(self.goal, self.start)

    def angular_acceleration(self, q: np.ndarray, eta: np.ndarray, s: float) -> np.ndarray:
        """d eta / dt = (K 2 log(g * conj(q)) - D eta + f(s)) / tau."""
        return (self.stiffness * quat_error(self.goal, q) - self.damping * eta + self.forcing(s)) / self.duration

    def fit(self, times: np.ndarray, quaternions: np.ndarray) -> "QuaternionDMP":
        """Learn start, goal, duration and weights from one orientation demonstration by LWR."""
        t, q = _check_trajectory(times, quaternions, 4, "demonstration")
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
        # make the sequence continuous on the double cover
        signs = np.cumprod(np.where(np.sum(q[1:] * q[:-1], axis=1) < 0, -1.0, 1.0))
        q[1:] *= signs[:, None]
        tau = float(t[-1])
        # angular velocity from consecutive samples, omega_k = 2 log(q_{k+1} conj(q_k)) / dt
        dq = 2.0 * quat_log(quat_multiply(q[1:], quat_conjugate(q[:-1]))) / np.diff(t)[:, None]
        mid = 0.5 * (t[1:] + t[:-1])
        omega = np.stack([np.interp(t, mid, dq[:, i]) for i in range(3)], axis=1)
        omega[0] = omega[-1] = 0.0
        domega = np.gradient(omega, t, axis=0)
        self.duration = tau
        self.start, self.goal = q[0].copy(), q[-1].copy()
        s = self.canonical.phase(t, tau)
        targets = (
            tau * tau * domega - self.stiffness * quat_error(self.goal, q) + self.damping * tau * omega
        )
        self.weights = lwr_weights(s, targets, self.centres, self.widths)
        return self

    def rollout(self, dt: float, duration: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Integrate from ``start`` at rest with fixed-step RK4 (quaternion renormalised each
        step); returns (times, quaternions (T, 4))."""
        from grasp.integrate import rk4_step

        end = self.duration if duration is None else duration
        n = int(round(end / dt))
        state = np.concatenate([[1.0], self.start, np.zeros(3)])
        out = np.empty((n + 1, 4))
        out[0] = self.start
        tau, alpha = self.duration, self.alpha

        def derivative(_t: float, y: np.ndarray) -> np.ndarray:
            s, q, eta = y[0], y[1:5], y[5:]
            qdot = 0.5 * quat_multiply(np.concatenate([[0.0], eta]), q) / tau
            return np.concatenate([[-alpha * s / tau], qdot, self.angular_acceleration(q, eta, s)])

        for k in range(n):
            state = rk4_step(derivative, k * dt, state, dt)
            state[1:5] /= np.linalg.norm(state[1:5])
            out[k + 1] = state[1:5]
        return dt * np.arange(n + 1), out


# --------------------------------------------------------------------------- rhythmic DMP


class RhythmicDMP:
    """Periodic DMP with a transient (thesis Appendix B, Eq B.4-B.11; Ernesti et al. 2012).

    Canonical system (Eq B.4) on the phase plane, tau_p = T_p / (2 pi):
        tau_p phi' = 1,   tau_p r' = eta (a - r)          (alpha = 1, beta = 0 in Eq B.4)
    so r rises from ``r0`` to the limit-cycle radius a (with the default eta = 0.5 it reaches
    95 % of a after about one period, the length of a typical transient).  Transformation
    system (Eq B.5, B.6):
        tau_p v' = K (g - x) - D v + f(phi, r),   tau_p x' = v
    around the anchor g.  The forcing term (Eq B.7) mixes M transient basis functions of r,
    faded out on the limit cycle by 1 - b(r), and N periodic basis functions of phi, faded in
    by b(r) = exp(-upsilon (r - a)^2) (Eq B.10/B.11 as the text describes them: the transient
    part vanishes close to the limit cycle, the periodic part away from it):
        f = (sum_j (1 - b) psi_j(r) w_t,j + sum_i b phi_i(phi) w_p,i) / (sum_j (1 - b) psi_j + sum_i b phi_i)
    The periodic basis is the von Mises form exp(h (cos(phi - c_i) - 1)), smooth across 2 pi
    (Eq B.3's Gaussian of mod(phi, 2 pi) has a seam there).  Weights are fitted by linear
    least squares on one demonstration.
    """

    def __init__(
        self,
        n_dims: int,
        period: float,
        n_periodic: int = 20,
        n_transient: int = 10,
        *,
        stiffness: float = DEFAULT_STIFFNESS,
        damping: float | None = None,
        eta: float = 0.5,
        radius: float = 1.0,
        r0: float = 0.0,
        fade: float = 10.0,
        anchor: np.ndarray | None = None,
    ) -> None:
        if not isinstance(n_dims, (int, np.integer)) or n_dims < 1:
            raise ValueError(f"n_dims must be a positive integer, got {n_dims!r}")
        for name, value in (("period", period), ("eta", eta), ("radius", radius), ("fade", fade),
                            ("stiffness", stiffness)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        if not (0 <= r0 < radius):
            raise ValueError("r0 must lie in [0, radius)")
        if n_periodic < 2 or n_transient < 2:
            raise ValueError("need at least two periodic and two transient basis functions")
        self.n_dims = int(n_dims)
        self.period = float(period)
        self.stiffness = float(stiffness)
        self.damping = 2.0 * math.sqrt(self.stiffness) if damping is None else float(damping)
        self.eta, self.radius, self.r0, self.fade = float(eta), float(radius), float(r0), float(fade)
        self.periodic_centres = np.linspace(0.0, 2 * np.pi, n_periodic, endpoint=False)
        self.periodic_width = 2.5 * n_periodic / (2 * np.pi)  # von Mises concentration
        self.transient_centres = np.linspace(r0, radius, n_transient)
        gap = (radius - r0) / (n_transient - 1)
        self.transient_width = 1.0 / gap**2
        self.weights = np.zeros((self.n_dims, n_transient + n_periodic))
        self.anchor = np.zeros(self.n_dims) if anchor is None else finite_array(anchor, (self.n_dims,), "anchor")

    @property
    def tau(self) -> float:
        """tau_p = T_p / (2 pi)."""
        return self.period / (2 * np.pi)

    def canonical(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """(phi(t), r(t)) of Eq B.4 from phi(0) = 0, r(0) = r0."""
        t = np.asarray(t, dtype=float)
        r = self.radius - (self.radius - self.r0) * np.exp(-self.eta * t / self.tau)
        return t / self.tau, r

    def features(self, phi: np.ndarray | float, r: np.ndarray | float) -> np.ndarray:
        """Normalised faded basis of Eq B.7, shape (..., n_transient + n_periodic)."""
        phi = np.asarray(phi, dtype=float)[..., None]
        r = np.asarray(r, dtype=float)[..., None]
        b = np.exp(-self.fade * (r - self.radius) ** 2)
        transient = (1.0 - b) * np.exp(-self.transient_width * (r - self.transient_centres) ** 2)
        periodic = b * np.exp(self.periodic_width * (np.cos(phi - self.periodic_centres) - 1.0))
        basis = np.concatenate([transient, periodic], axis=-1)
        return basis / np.maximum(basis.sum(axis=-1, keepdims=True), 1e-300)

    def forcing(self, phi: np.ndarray | float, r: np.ndarray | float) -> np.ndarray:
        return self.features(phi, r) @ self.weights.T

    def fit(self, times: np.ndarray, positions: np.ndarray, anchor: np.ndarray | None = None) -> "RhythmicDMP":
        """Fit the weights to a demonstration that starts at rest, blends into the periodic
        pattern and ends on it; the anchor defaults to the mean over the last period."""
        t, y = _check_trajectory(times, positions, self.n_dims, "demonstration")
        if t[-1] < self.period:
            raise ValueError("the demonstration must cover at least one period")
        last = t >= t[-1] - self.period
        self.anchor = y[last].mean(axis=0) if anchor is None else finite_array(anchor, (self.n_dims,), "anchor")
        xd = np.gradient(y, t, axis=0)
        xdd = np.gradient(xd, t, axis=0)
        tau = self.tau
        targets = tau * tau * xdd - self.stiffness * (self.anchor - y) + self.damping * tau * xd
        phi, r = self.canonical(t)
        features = self.features(phi, r)
        ridge = 1e-8 * np.eye(features.shape[1])
        self.weights = np.linalg.solve(features.T @ features + ridge, features.T @ targets).T
        return self

    def rollout(self, start: np.ndarray, dt: float, duration: float) -> tuple[np.ndarray, np.ndarray]:
        """Integrate from ``start`` at rest with fixed-step RK4; returns (times, positions)."""
        from grasp.integrate import rk4_step

        x0 = finite_array(start, (self.n_dims,), "start")
        n = int(round(duration / dt))
        d, tau = self.n_dims, self.tau
        state = np.concatenate([[0.0, self.r0], x0, np.zeros(d)])
        out = np.empty((n + 1, d))
        out[0] = x0

        def derivative(_t: float, z: np.ndarray) -> np.ndarray:
            phi, r, x, v = z[0], z[1], z[2:2 + d], z[2 + d:]
            acc = (self.stiffness * (self.anchor - x) - self.damping * v + self.forcing(phi, r)) / tau
            return np.concatenate([[1.0 / tau, self.eta * (self.radius - r) / tau], v / tau, acc])

        for k in range(n):
            state = rk4_step(derivative, k * dt, state, dt)
            out[k + 1] = state[2:2 + d]
        return dt * np.arange(n + 1), out
