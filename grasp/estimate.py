"""VSG parameter estimation from one demonstration (thesis Ch 6, §8.3.1).

The model is grasp-core's VSG (``grasp.vsg``, Eq 4.26, unit masses, critically damped springs).
Its acceleration is linear in the spring constants k and in their square roots (the damping
``2 sqrt(k)``)::

    a(t) = X(t) k - 2 V(t) sqrt(k) + a_known(t)                       (Eq 6.7)

``X`` holds the spring displacement terms of Eq 6.2–6.4 and ``V`` the velocity terms of
Eq 6.6, both built from ``grasp.vsg``'s ``*_spring_terms`` functions; ``a_known`` collects
what has no unknown: the limit springs of Eq 4.21 and a known external force f_e. The output
observations are the fingertip accelerations (Eq 6.5).

The scheme (Fig. 6.1):

1. The problem is split into the finger springs k_f (7), the contact springs (kc1, kcvf) and
   the stabilisation springs (ks1, ksvf); each is solved with the others fixed (Eq 6.9),
   sweeping over the three groups until Eq 6.10–6.13 hold.
2. The frames are cut into subsets of ``subset_size`` frames; each subset is solved on its own.
3. For each group solve, ``n_samples`` candidates around the previous estimate (Eq 6.19) are
   scored by the regularised error g_E (Eq 6.22 + 6.38) and the best starts the solver (Eq 6.20).
4. The solver is Total Least Squares by alternating steps: a parameter step, Levenberg–Marquardt
   on the data-corrected velocities (Eq 6.17; on sqrt(k) with the exact Hessian of that
   quadratic residual, :func:`levenberg_marquardt`, and in closed form when one constant is
   free, :func:`single_constant_minimum`), and a data-correction step on the velocities
   (Eq 6.18, 6.39–6.41).
5. Non-negativity: the parameter step runs inside the active-set loop of Lawson & Hanson
   (Eq 6.34–6.37).
6. g_E carries the Tikhonov term ``gamma |k|^2`` (Eq 6.38); the frame residuals are weighted by
   the inverse of the tridiagonal covariance C2 (Eq 6.47, 6.49) estimated from the residuals of
   the previous iteration's estimate.
7. Subset solutions near zero or more than 20 % from the mean are infeasible and discarded; the
   feasible ones are fused by their mean; outer iterations repeat 2–7 around the fused estimate
   until Eq 6.10 holds.

Every group solve works exactly on the 23 x 23 triangular factor of the subset's weighted data
(:func:`_reduced_factor`); steps 2–7 of one demonstration run as one compiled call (:func:`_scheme`;
numba, ``cache=True``: about 40 s CPU to compile once per installation, about 1 s to load in each
new process).

After the scheme (not in the thesis): :func:`refine_by_reproduction` refines its estimate, and
the preshape points, on the reproduced motion (an output-error fit, started at the scheme's estimate). The scheme fits
accelerations (equation error); on human-like, non-VSG motion that optimum reproduces the
demonstration 12–31 mm off (mocap-like) while constants reproducing it within 5–18 mm exist.
The learner (``grasp.learn``) runs both; the scheme stays the thesis's and its diagnostics
(subsets, feasible fraction, iterations) are those of the scheme alone.

Readings of the thesis made here (the text leaves them open):

* Eq 6.38 writes ``gamma |k|``; we use ``gamma |k|^2`` (the Tikhonov form, and a least-squares
  residual for LM) on the error averaged over the subset's rows, so one gamma serves any subset
  size. gamma is chosen on VSG-simulated grasps with known constants, as the thesis says:
  ``python -m bench.estimation --choose-gamma`` runs the recovery benchmark (all twelve
  Table 8.2 types, 2 s at 40 Hz, its settings) for gamma in {0, 1e-9, 1e-7, 1e-5, 1e-3} m^2,
  on noise-free positions and with 0.5 mm Gaussian noise, and keeps the gamma with the smallest
  worst relative error on the noisy grasps among those that still recover the noise-free ones
  within 1 % (``bench.estimation.pick_gamma``; bench/results/estimation_gamma.json). Worst
  relative errors, noise-free: 0.004 / 0.25 / 1.0 / 2.8 / 1.0; noisy: 1.48 / 1.50 / 4.4 /
  2.3 / 1.0 (1.0 = every constant pulled to 0). Only gamma = 0 recovers the noise-free grasps,
  and no gamma makes the noisy recovery usable (a penalty large enough to matter pulls the
  small constants, 1.0 in Table 8.2, to zero first), so
  :data:`DEFAULT_GAMMA` is 0; the subsets, the active set and the fusion keep the problem well
  posed on simulated data.
* Eq 6.41's data correction is taken as the minimum-norm (orthogonal) correction of each data
  point's velocities: for a row with residual r and damping coefficients b = 2 sqrt(k),
  ``delta_v = -r b / (kappa + |b|^2)``, where ``kappa = var(accel noise) / var(velocity noise)``
  follows from the Savitzky–Golay derivative filters that produced the data.
* Infeasible: ``|k_s| < null_fraction * |mean|`` or ``|k_s - mean| > 0.2 |mean|`` (vector norms),
  the mean taken over the not-null solutions and re-taken over the survivors until stable.
"""

from __future__ import annotations

import functools
import time
from dataclasses import asdict, dataclass, field

import numba
import numpy as np
from scipy.interpolate import make_interp_spline
from scipy.optimize import least_squares
from scipy.signal import savgol_coeffs
from threadpoolctl import ThreadpoolController

from grasp import vsg
from grasp.segment import SAVGOL_POLYORDER, savgol_window, smooth

GROUPS = ("finger", "contact", "stabilisation")
GROUP_SLICES = {"finger": slice(0, 7), "contact": slice(7, 9), "stabilisation": slice(9, 11)}

DEFAULT_GAMMA = 0.0
"""Tikhonov weight of Eq 6.38 (m^2): chosen on simulated data, see the module docstring."""


# --------------------------------------------------------------------------- observations


@dataclass
class Observations:
    """Observation matrices of one demonstration (T frames, 15 rows = 5 fingertips x 3).

    For group g with parameters k_g: response_g = X[g] k_g - 2 V[g] sqrt(k_g), arrays (T, 15, p_g).
    """

    t: np.ndarray
    X: dict[str, np.ndarray]
    V: dict[str, np.ndarray]
    accel: np.ndarray
    """(T, 15) observed fingertip accelerations (Eq 6.5)."""
    known: np.ndarray
    """(T, 15) acceleration with no unknown parameter (limit springs, external force)."""
    kappa: float = 1.0
    """Noise variance ratio accel/velocity (1/s^2) used by the data correction."""

    @property
    def n_frames(self) -> int:
        return len(self.t)

    def subset(self, idx: np.ndarray) -> Observations:
        return Observations(self.t[idx], {g: m[idx] for g, m in self.X.items()},
                            {g: m[idx] for g, m in self.V.items()}, self.accel[idx],
                            self.known[idx], self.kappa)

    @functools.cached_property
    def columns(self) -> np.ndarray:
        """(T, 15, 23) M = [X V y0]: the displacement columns X (11), the velocity columns V
        (11) and y0 = accel - known. The residual of constants k is ``M @ coefficients(k)``."""
        X = np.concatenate([self.X[g] for g in GROUPS], axis=2)
        V = np.concatenate([self.V[g] for g in GROUPS], axis=2)
        return np.concatenate([X, V, (self.accel - self.known)[..., None]], axis=2)

    def residual(self, k: np.ndarray) -> np.ndarray:
        """(T, 15) observed minus modelled acceleration for the full parameter vector (11,)."""
        return self.columns @ coefficients(np.asarray(k, dtype=float))


@numba.njit(cache=True)
def coefficients(k: np.ndarray) -> np.ndarray:
    """(23,) c with ``M c = y0 - X k + 2 V sqrt(k)``, the residual of constants k (11,) as a
    combination of the columns M = [X V y0] (:attr:`Observations.columns`, Eq 6.7)."""
    n = k.shape[0]
    c = np.empty(2 * n + 1)
    for j in range(n):
        c[j] = -k[j]
        c[n + j] = 2.0 * np.sqrt(max(k[j], 0.0))
    c[2 * n] = 1.0
    return c


def _linear_sqrt_terms(f0: np.ndarray, f1: np.ndarray, f4: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Split a force ``f(k) = L + k E - 2 sqrt(k) D`` of one critically damped spring constant
    into (E, D) from f(0) = L, f(1) = L + E - 2D and f(4) = L + 4E - 4D."""
    E = 0.5 * (f4 - 2.0 * f1 + f0)
    D = 0.5 * (f0 + E - f1)
    return E, D


def build_observations(t: np.ndarray, x: np.ndarray, v: np.ndarray, a: np.ndarray,
                       geometry: vsg.VSGParameters, external: np.ndarray | None = None,
                       kappa: float = 1.0) -> Observations:
    """Observation matrices (Eq 6.2–6.6) of in-hand fingertip states.

    The columns come from grasp-core's model itself: the acceleration of Eq 4.26 composed, as
    ``grasp.vsg.vsg_acceleration`` does, of its three group force functions (evaluated for all
    frames at once; a test checks the two agree). With one spring constant k_j set and all
    others zero, the acceleration is
    ``L + k_j E_j - 2 sqrt(k_j) D_j``, so three evaluations (k_j = 0, 1, 4) give the displacement
    column E_j (Eq 6.2–6.4) and the velocity column D_j (Eq 6.6); L (all constants zero) is the
    limit-spring part of Eq 4.21, which has no unknown. The estimator thus explains the data
    with exactly the model that reproduces it.

    Args:
        t: (T,) VSG time (s, 0 at the start of the grasp).
        x, v, a: (T, 5, 3) fingertip positions (m), velocities (m/s), accelerations (m/s^2).
        geometry: the VSG instance whose spring lengths, contacts, limits, timing and involved
            fingers the data are explained with (its stiffness is ignored).
        external: optional known external force f_e, (T, 5, 3) m/s^2 (unit masses).
    """
    T = len(t)
    n = vsg.N_PARAMETERS
    x = np.asarray(x, dtype=float)
    v = np.asarray(v, dtype=float)
    p = geometry
    t = np.asarray(t, dtype=float)
    anchors = p.contact_anchors(t)  # (T, 5, 3)

    def acceleration(k: np.ndarray) -> np.ndarray:
        """vsg_acceleration (Eq 4.26) for all frames at once, from the same group forces."""
        q = p.replace(stiffness=k)
        kc = q.contact_stiffness(t)  # (T, 5)
        return (vsg.finger_spring_forces(x, v, q.finger_constants, q.finger_lengths)
                + vsg.contact_spring_forces(x, v, anchors, kc)
                + vsg.stabilisation_spring_forces(
                    x, v, q.stabilisation_constants, q.stabilisation_lengths,
                    q.stabilisation_min, q.stabilisation_max, q.limit_stiffness)).reshape(T, 15)

    f0 = acceleration(np.zeros(n))
    E = np.empty((T, 15, n))
    D = np.empty((T, 15, n))
    for j in range(n):
        unit = np.eye(n)[j]
        E[:, :, j], D[:, :, j] = _linear_sqrt_terms(f0, acceleration(unit), acceleration(4.0 * unit))
    known = f0 if external is None else f0 + np.asarray(external, dtype=float).reshape(T, 15)
    X = {g: E[:, :, GROUP_SLICES[g]].copy() for g in GROUPS}
    V = {g: D[:, :, GROUP_SLICES[g]].copy() for g in GROUPS}
    return Observations(t=np.asarray(t, float), X=X, V=V, accel=a.reshape(T, 15),
                        known=known, kappa=kappa)


# --------------------------------------------------------------------------- weighting (Eq 6.47)


@numba.njit(cache=True)
def _c2_factor(e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The lower bidiagonal Cholesky factor L of C2 (Eq 6.47) from residuals e (Tl, m):
    L[t, t] = d[t], L[t, t-1] = l[t].

    C2 is tridiagonal: sigma_t^2 on the diagonal (per-frame residual variance, scaled to unit
    mean) and rho sigma_t^2 beside it, rho the lag-one correlation of the residuals, clipped to
    |rho| <= 0.45; where that C2 is not positive definite (a pivot <= 0), its diagonal alone."""
    T = e.shape[0]
    var = np.empty(T)
    for t in range(T):
        var[t] = np.mean(e[t] ** 2)
    var = np.maximum(var, 1e-6 * max(var.mean(), 1e-30))
    var = var / var.mean()
    num = np.sum(e[1:] * e[:-1])
    den = np.sqrt(np.sum(e[1:] ** 2) * np.sum(e[:-1] ** 2)) + 1e-300
    rho = min(max(num / den, -0.45), 0.45)
    d = np.empty(T)
    off = np.zeros(T)
    d[0] = np.sqrt(var[0])
    for t in range(1, T):
        off[t] = rho * var[t - 1] / d[t - 1]
        pivot = var[t] - off[t] ** 2
        if not pivot > 0.0:
            return np.sqrt(var), np.zeros(T)
        d[t] = np.sqrt(pivot)
    return d, off


@numba.njit(cache=True)
def _whiten(d: np.ndarray, off: np.ndarray, M: np.ndarray) -> np.ndarray:
    """L^-1 M (forward substitution) for the bidiagonal L of :func:`_c2_factor`, M (Tl, m)."""
    out = np.empty_like(M)
    out[0] = M[0] / d[0]
    for t in range(1, M.shape[0]):
        out[t] = (M[t] - off[t] * out[t - 1]) / d[t]
    return out


def c2_whitening(residual: np.ndarray) -> np.ndarray:
    """Whitening matrix A = L^-1 (Tl x Tl) with A^T A = W = C2^-1 (Eq 6.47), C2 = L L^T of
    :func:`_c2_factor` (scaled to unit mean variance)."""
    e = np.ascontiguousarray(residual.reshape(len(residual), -1), dtype=float)
    return _whiten(*_c2_factor(e), np.eye(len(e)))


# --------------------------------------------------------------------------- one group's solver


TYPICAL_K: tuple[float, ...] = (10.0,) * 7 + (40.0, 30.0, 10.0, 5.0)
"""Typical sizes of the eleven constants in Table 8.2 (1/s^2)."""


@dataclass
class EstimationConfig:
    """Meta parameters of the scheme (§8.3.1 values where the thesis gives them)."""

    subset_size: int = 20
    """Frames per subset (thesis: 20 simulated, 20–25 mocap, 8–10 stereo)."""
    interleaved: bool = True
    """Cut the frames into interleaved subsets (every n-th frame, each spanning the whole
    grasp) rather than contiguous windows; see :func:`subset_indices`."""
    n_samples_initial: int = 1000
    n_samples: int = 100
    """Proximity samples (Eq 6.19): first subset of the first iteration, then."""
    sample_scale: tuple[float, float, float] = (0.3, 0.3, 0.3)
    """a_f, a_c, a_s of Eq 6.19, relative to max(k_prev, typical size ``initial``)."""
    gamma: float = DEFAULT_GAMMA
    lm_tolerance: float = 1e-8
    """xtol (relative step) of the Levenberg–Marquardt parameter step; ftol is 100x smaller."""
    tls_iterations: int = 2
    max_sweeps: int = 20
    max_outer: int = 3
    epsilon: float = 1e-4
    """Eq 6.10: relative change |k_i - k_i-1| / |k_i-1| below which an estimate has converged."""
    delta: tuple[float, float, float] = (np.inf, np.inf, np.inf)
    """Eq 6.11–6.13 error bounds (mean squared residual, (m/s^2)^2) per group."""
    feasible_tolerance: float = 0.2
    null_fraction: float = 0.05
    weighted: bool = True
    initial: tuple[float, ...] = TYPICAL_K
    """Centre of the first proximity sampling (no previous estimate yet), typical Table 8.2 sizes."""
    seed: int = 0

    def to_dict(self) -> dict:
        d = asdict(self)
        d["delta"] = [float(x) for x in self.delta]
        return d


@numba.njit(cache=True)
def _reduced_factor(M: np.ndarray, residual: np.ndarray, weighted: bool) -> np.ndarray:
    """One subset reduced to the triangular factor of all its weighted columns (§6.3).

    M (Tl, 15 * 23) holds the subset's columns [X V y0] (:attr:`Observations.columns`): the
    displacement columns X (11), the velocity columns V (11) and y0 = accel - known. They are
    whitened along the frame axis by the C2 of ``residual`` (Tl, 15) (Eq 6.47,
    :func:`_c2_factor`; ``weighted`` False: not) and scaled by 1/sqrt(rows) (g_E is the mean
    weighted squared error). Every quantity of a group solve is a linear combination M c of
    these 23 columns: the target of Eq 6.9 (y0 minus the other groups' responses), the group's
    residual, and its data-corrected velocities (the correction of Eq 6.41 is the residual
    times a row vector, so it stays in the span). With M = Q R, |M c| = |R c|, so g_E, the
    proximity sampling, LM and the data correction all run exactly on the (min(rows, 23), 23)
    triangular R returned; the weighted data are factored once per subset and outer iteration
    instead of once per group solve."""
    if weighted:
        M = _whiten(*_c2_factor(residual), M)
    n_cols = 2 * _N + 1
    rows = M.size // n_cols
    return np.linalg.qr(np.ascontiguousarray(M).reshape(rows, n_cols) / np.sqrt(rows))[1]


# The group solve below runs compiled (numba): on the 23 reduced rows a whole LM step is a few
# hundred flops, and numpy's per-call overhead made the scheme spend nearly all its time in
# Python (1.9 s CPU on the eight mocap-like benchmark demonstrations, 65 % of it in LM).
_GROUP_LO = np.array([GROUP_SLICES[g].start for g in GROUPS])
_GROUP_HI = np.array([GROUP_SLICES[g].stop for g in GROUPS])
_N = vsg.N_PARAMETERS


@numba.njit(cache=True)
def _reduced_cost(Xr: np.ndarray, Vr: np.ndarray, yr: np.ndarray, gamma: float,
                  K: np.ndarray) -> np.ndarray:
    """g_E (Eq 6.22 + 6.38, weighted) of candidate vectors K (m, p) on reduced rows: the
    responses of all candidates at once (two matrix products, BLAS), as the proximity
    sampling scores up to 1000 candidates per group."""
    r = K @ Xr.T - 2.0 * (np.sqrt(np.maximum(K, 0.0)) @ Vr.T)
    out = np.empty(K.shape[0])
    for i in range(K.shape[0]):
        total = 0.0
        for row in range(yr.shape[0]):
            total += (r[i, row] - yr[row]) ** 2
        for j in range(K.shape[1]):
            total += gamma * K[i, j] * K[i, j]
        out[i] = total
    return out


@numba.njit(cache=True)
def _lm_cost(Xf: np.ndarray, Vf: np.ndarray, yf: np.ndarray, gamma: float, th: np.ndarray,
             r: np.ndarray) -> float:
    """g_E at theta = sqrt(k) (the residual written into ``r``)."""
    total = 0.0
    for j in range(th.shape[0]):
        total += gamma * th[j] ** 4
    for row in range(yf.shape[0]):
        s = -yf[row]
        for j in range(th.shape[0]):
            s += (Xf[row, j] * th[j] - 2.0 * Vf[row, j]) * th[j]
        r[row] = s
        total += s * s
    return total


@numba.njit(cache=True)
def _solve_small(A: np.ndarray, b: np.ndarray, x: np.ndarray) -> None:
    """x = A^-1 b by Gaussian elimination with partial pivoting, A (p, p) overwritten (the
    LM systems have p <= 7 unknowns, where LAPACK's call costs more than the elimination); a
    zero pivot gives a non-finite x, which the caller's cost test rejects."""
    p = b.shape[0]
    for j in range(p):
        x[j] = b[j]
    for c in range(p):
        piv = c
        for row in range(c + 1, p):
            if abs(A[row, c]) > abs(A[piv, c]):
                piv = row
        if piv != c:
            for j in range(p):
                A[c, j], A[piv, j] = A[piv, j], A[c, j]
            x[c], x[piv] = x[piv], x[c]
        for row in range(c + 1, p):
            factor = A[row, c] / A[c, c]
            for j in range(c, p):
                A[row, j] -= factor * A[c, j]
            x[row] -= factor * x[c]
    for c in range(p - 1, -1, -1):
        s = x[c]
        for j in range(c + 1, p):
            s -= A[c, j] * x[j]
        x[c] = s / A[c, c]


@numba.njit(cache=True)
def levenberg_marquardt(Xf: np.ndarray, Vf: np.ndarray, yf: np.ndarray, k0: np.ndarray,
                        gamma: float, xtol: float, max_evaluations: int
                        ) -> tuple[np.ndarray, int]:
    """Levenberg–Marquardt (Eq 6.27–6.29) on the free constants of
    ``r = Xf k - 2 Vf sqrt(k) - yf`` (plus ``gamma |k|^2``); returns (k, residual evaluations).

    The iteration runs on theta = sqrt(k), in which the residual is a quadratic polynomial,
    ``Xf theta^2 - 2 Vf theta - yf``: the same objective and the same minima, without the
    infinite curvature of sqrt(k) at small k. Its second derivatives are known in closed form
    (d^2 r / d theta_j^2 = 2 Xf[:, j], no mixed terms), so the LM step uses the exact Hessian
    ``J^T J + 2 diag(Xf^T r)`` instead of Gauss–Newton's ``J^T J``: the residuals of human
    demonstrations under the VSG are large (model error), where Gauss–Newton converges only
    linearly (8.4 residual evaluations per call on the mocap-like benchmark, 4–5 with the exact
    Hessian). Marquardt's damping ``lambda diag(J^T J)`` keeps the step a descent step where
    that Hessian is indefinite; lambda is divided by 3 after a successful step and multiplied by
    4 after a failed one. A theta < 0 is returned as k = -theta^2 < 0 (its damping would be
    negative), which the active set (Eq 6.37) steps back from as from a negative k. Stops when
    the step is below ``xtol`` relative to |theta|, or the cost falls by less than
    ``1e-2 xtol`` relative, or after ``max_evaluations``. (It replaces MINPACK's lmder through
    ``scipy.optimize.leastsq``, whose wrapper and callbacks cost more than the problem.)
    """
    n_rows, p = Xf.shape
    th = np.sqrt(np.maximum(k0, 0.0))
    r = np.empty(n_rows)
    r_try = np.empty(n_rows)
    f = _lm_cost(Xf, Vf, yf, gamma, th, r)
    evaluations = 1
    lam = 1e-3
    J = np.empty((n_rows, p))
    H = np.empty((p, p))
    A = np.empty((p, p))
    d = np.empty(p)
    g = np.empty(p)
    step = np.empty(p)
    th_try = np.empty(p)
    while evaluations < max_evaluations and f > 0.0:
        for row in range(n_rows):
            for j in range(p):
                J[row, j] = 2.0 * (Xf[row, j] * th[j] - Vf[row, j])
        for a in range(p):
            for b in range(a, p):
                s = 0.0
                for row in range(n_rows):
                    s += J[row, a] * J[row, b]
                H[a, b] = s
                H[b, a] = s
        d_max = 0.0
        for j in range(p):
            d_max = max(d_max, H[j, j])
        for j in range(p):
            d[j] = max(H[j, j], 1e-12 * max(d_max, 1e-300))
            curvature = 0.0
            gj = 0.0
            for row in range(n_rows):
                curvature += Xf[row, j] * r[row]
                gj += J[row, j] * r[row]
            H[j, j] += 2.0 * curvature + 6.0 * gamma * th[j] * th[j]
            g[j] = -(gj + 2.0 * gamma * th[j] ** 3)
        while True:
            for a in range(p):
                for b in range(p):
                    A[a, b] = H[a, b]
                A[a, a] += lam * d[a]
            _solve_small(A, g, step)
            for j in range(p):
                th_try[j] = th[j] + step[j]
            f_try = _lm_cost(Xf, Vf, yf, gamma, th_try, r_try)
            evaluations += 1
            if f_try < f or evaluations >= max_evaluations or lam > 1e16:
                break
            lam *= 4.0
        if not f_try < f:
            break
        small_step = step @ step <= xtol ** 2 * (th @ th + xtol ** 2)
        small_gain = f - f_try <= 1e-2 * xtol * f
        th, th_try = th_try, th
        r, r_try = r_try, r
        f = f_try
        lam /= 3.0
        if small_step or small_gain:
            break
    return np.sign(th) * th * th, evaluations


@numba.njit(cache=True)
def _cubic_real_roots(a: float, b: float, c: float, d: float) -> np.ndarray:
    """The real roots of ``a t^3 + b t^2 + c t + d`` (a != 0) in closed form: the root of
    largest magnitude by Cardano's formula (one real root) or Viète's trigonometric form (three),
    the others from the deflated quadratic by its cancellation-free formula, each polished by two
    Newton steps on the cubic (LAPACK's eigenvalues of the companion matrix, ``np.roots``, cost
    10 µs a call, as much as a whole seven-constant LM solve)."""
    B, C, D = b / a, c / a, d / a
    p = C - B * B / 3.0
    q = 2.0 * B ** 3 / 27.0 - B * C / 3.0 + D
    disc = 0.25 * q * q + p ** 3 / 27.0
    if disc > 0.0:
        s = np.sqrt(disc)
        u, w = -0.5 * q + s, -0.5 * q - s
        first = np.sign(u) * abs(u) ** (1.0 / 3.0) + np.sign(w) * abs(w) ** (1.0 / 3.0)
    elif p == 0.0:
        first = 0.0
    else:
        m = 2.0 * np.sqrt(-p / 3.0)
        phi = np.arccos(min(max(3.0 * q / (p * m), -1.0), 1.0)) / 3.0
        three = m * np.cos(phi - 2.0 * np.pi * np.arange(3) / 3.0) - B / 3.0
        first = three[np.argmax(np.abs(three))] + B / 3.0
    first -= B / 3.0
    for _ in range(2):
        slope = (3.0 * first + 2.0 * B) * first + C
        if slope != 0.0:
            first -= (((first + B) * first + C) * first + D) / slope
    # t^3 + B t^2 + C t + D = (t - first)(t^2 + e t + f)
    e = B + first
    f = -D / first if first != 0.0 else C + e * first
    quad = e * e - 4.0 * f
    if quad < 0.0:
        roots = np.array([first])
    else:
        h = -0.5 * (e + (np.sqrt(quad) if e >= 0.0 else -np.sqrt(quad)))
        roots = np.array([first, h, f / h if h != 0.0 else 0.0])
    for i in range(1, roots.shape[0]):
        for _ in range(2):
            slope = (3.0 * roots[i] + 2.0 * B) * roots[i] + C
            if slope != 0.0:
                roots[i] -= (((roots[i] + B) * roots[i] + C) * roots[i] + D) / slope
    return roots


@numba.njit(cache=True)
def single_constant_minimum(x: np.ndarray, v: np.ndarray, y: np.ndarray, gamma: float) -> float:
    """The exact minimiser k >= 0 of g_E for one free constant: with theta = sqrt(k) >= 0,
    ``|x theta^2 - 2 v theta - y|^2 + gamma theta^4`` is a quartic whose stationary points are the
    roots of the cubic ``(x.x + gamma) theta^3 - 3 x.v theta^2 + (2 v.v - x.y) theta + v.y``
    (:func:`_cubic_real_roots`); the smallest g_E among its real positive roots and theta = 0 is
    the minimum (the closed form of the LM step when the active set leaves one constant free)."""
    xx, xv, vv, xy, vy = x @ x, x @ v, v @ v, x @ y, v @ y
    best_th, best_f = 0.0, y @ y
    if xx + gamma > 0.0:
        roots = _cubic_real_roots(xx + gamma, -3.0 * xv, 2.0 * vv - xy, vy)
    else:  # the constant has no displacement column: a quadratic, one stationary point
        roots = np.array([-vy / max(2.0 * vv, 1e-300)])
    for th in roots:
        if th > 0.0:
            r = x * th * th - 2.0 * v * th - y
            f = r @ r + gamma * th ** 4
            if f < best_f:
                best_th, best_f = th, f
    return best_th * best_th


KKT_PROBES = np.array([0.01, 0.1, 1.0])
"""Magnitudes (fractions of a constant's typical size) at which the KKT check probes a zero."""


@numba.njit(cache=True)
def _lm_active_set(Xw: np.ndarray, Vw: np.ndarray, yw: np.ndarray, gamma: float,
                   k0: np.ndarray, typical: np.ndarray, tol: float) -> tuple[np.ndarray, int]:
    """Parameter step: min g_E(k) s.t. k >= 0 on reduced rows (:func:`_reduced_factor`) by
    the active set method (Eq 6.34–6.37) around Levenberg–Marquardt (Eq 6.27–6.29) on the
    free parameters (:func:`single_constant_minimum` when one is free)."""
    p = k0.shape[0]
    k = np.maximum(k0, 0.0)
    free = k > 0.0
    if not free.any():
        free[:] = True
        k = 0.1 * typical
    iterations = 0
    released_once = np.zeros(p, dtype=np.bool_)
    n_probes = KKT_PROBES.shape[0]
    for _ in range(2 * p + 2):
        idx = np.flatnonzero(free)
        if idx.size:
            if idx.size == 1:
                j = idx[0]
                x_free = np.array([single_constant_minimum(np.ascontiguousarray(Xw[:, j]),
                                                           np.ascontiguousarray(Vw[:, j]),
                                                           yw, gamma)])
                it = 1
            else:
                x_free, it = levenberg_marquardt(np.ascontiguousarray(Xw[:, idx]),
                                                 np.ascontiguousarray(Vw[:, idx]), yw,
                                                 k[idx], gamma, tol, 200 * (idx.size + 1))
            iterations += it
            k_new = k.copy()
            k_new[idx] = x_free
            negative = k_new < 0.0
            if negative.any():
                # Lawson–Hanson step back to the feasible boundary (Eq 6.37)
                ratio = np.full(p, np.inf)
                for j in range(p):
                    if negative[j]:
                        ratio[j] = k[j] / (k[j] - k_new[j])
                alpha = min(max(ratio.min(), 0.0), 1.0)
                k = k + alpha * (k_new - k)
                hit = negative & ((k <= 1e-9 + 1e-6 * np.abs(k_new - k))
                                  | (ratio <= alpha + 1e-12))
                k[hit] = 0.0
                free &= ~hit
                continue
            k = k_new
        # KKT check of the zero set (Eq 6.34): release a constant whose increase lowers g_E.
        # g_E is not convex in k (the damping grows with sqrt(k), infinitely steep at 0), so
        # the one-sided derivative at 0 can point up while a larger k lies lower: probe a few
        # magnitudes up to the typical size of the constant instead of an infinitesimal step.
        # The first probe (by constant, then magnitude) that lowers g_E is taken; a constant
        # is released once (no cycling, Lawson–Hanson).
        candidates = np.flatnonzero(~free & ~released_once)
        if not candidates.size:
            break
        trials = np.empty((candidates.size * n_probes, p))
        for c in range(candidates.size):
            for m in range(n_probes):
                trials[c * n_probes + m] = k
                trials[c * n_probes + m, candidates[c]] = KKT_PROBES[m] * typical[candidates[c]]
        base = _reduced_cost(Xw, Vw, yw, gamma, k.reshape(1, p))[0]
        lower = np.flatnonzero(_reduced_cost(Xw, Vw, yw, gamma, trials) < base)
        if not lower.size:
            break
        m = candidates[lower[0] // n_probes]
        free[m] = True
        released_once[m] = True
        k = trials[lower[0]].copy()
    return np.maximum(k, 0.0), iterations


@numba.njit(cache=True)
def _solve_group(R: np.ndarray, lo: int, hi: int, k_all: np.ndarray, kappa: float,
                 gamma: float, typical: np.ndarray, psi: np.ndarray, a: float,
                 tls_iterations: int, lm_tolerance: float, epsilon: float
                 ) -> tuple[np.ndarray, int, float]:
    """One spring group (constants lo:hi) on one subset with the others fixed at ``k_all``
    (Eq 6.9): proximity sampling around the previous estimate with the normal draws ``psi``
    (m, p) (Eq 6.19–6.20; m = 0: none), then TLS by alternating LM parameter steps (Eq 6.17)
    and data-correction steps on the velocities (Eq 6.18, 6.39–6.41). Returns (k, LM
    evaluations, g_E). Every vector is a combination of the columns of :func:`_reduced_factor`:
    the target y (y0 minus the other groups' responses) and the residual."""
    n = _N
    p = hi - lo
    Xr = np.ascontiguousarray(R[:, lo:hi])
    Vr = np.ascontiguousarray(R[:, n + lo:n + hi])
    c_y = np.zeros(2 * n + 1)
    c_y[2 * n] = 1.0
    c_y[:n] = -k_all
    c_y[n:2 * n] = 2.0 * np.sqrt(np.maximum(k_all, 0.0))
    c_y[lo:hi] = 0.0
    c_y[n + lo:n + hi] = 0.0
    yr = R @ c_y
    k_prev = k_all[lo:hi].copy()
    if psi.shape[0] > 0:
        cand = np.empty((psi.shape[0] + 1, p))
        cand[0] = k_prev
        cand[1:] = np.abs(k_prev + a * np.maximum(k_prev, typical) * psi)
        k = cand[np.argmin(_reduced_cost(Xr, Vr, yr, gamma, cand))].copy()
    else:
        k = k_prev
    iterations = 0
    V_corr = Vr
    for _ in range(tls_iterations):
        k_new, it = _lm_active_set(Xr, V_corr, yr, gamma, k, typical, lm_tolerance)
        iterations += it
        # data correction (M-step): the orthogonal correction of each row's velocities,
        # delta = -r b^T / (kappa + |b|^2), r the residual of the uncorrected data (Eq 6.41)
        b = 2.0 * np.sqrt(k_new)
        c_r = c_y.copy()
        c_r[lo:hi] = -k_new
        c_r[n + lo:n + hi] = b
        V_corr = Vr - np.outer(R @ c_r, b / (kappa + b @ b))
        done = np.linalg.norm(k_new - k) <= epsilon * max(np.linalg.norm(k), 1e-9)
        k = k_new
        if done:
            break
    cost = _reduced_cost(Xr, V_corr, yr, gamma, k.reshape(1, p))[0]
    return k, iterations, cost


@numba.njit(cache=True)
def _solve_subset(R: np.ndarray, k_prev: np.ndarray, kappa: float, gamma: float,
                  typical: np.ndarray, scales: np.ndarray, psi_f: np.ndarray,
                  psi_c: np.ndarray, psi_s: np.ndarray, tls_iterations: int,
                  lm_tolerance: float, epsilon: float, max_sweeps: int, delta: np.ndarray
                  ) -> tuple[np.ndarray, int, int]:
    k = k_prev.copy()
    lm_total = 0
    sweeps = 0
    for sweep in range(1, max_sweeps + 1):
        sweeps = sweep
        k_old = k.copy()
        bounded = True
        for g in range(3):
            lo, hi = _GROUP_LO[g], _GROUP_HI[g]
            psi = psi_f if g == 0 else (psi_c if g == 1 else psi_s)
            if sweep > 1:
                psi = psi[:0]
            k_g, it, cost = _solve_group(R, lo, hi, k, kappa, gamma, typical[lo:hi].copy(), psi,
                                         scales[g], tls_iterations, lm_tolerance, epsilon)
            k[lo:hi] = k_g
            lm_total += it
            bounded = bounded and cost < delta[g]
        change = np.linalg.norm(k - k_old) / max(np.linalg.norm(k_old), 1e-9)
        if change < epsilon and bounded:
            break
    return k, sweeps, lm_total


# --------------------------------------------------------------------------- subsets and fusion


@dataclass
class SubsetResult:
    frames: tuple[int, int]
    """First and last frame of the subset."""
    k: np.ndarray
    sweeps: int
    lm_iterations: int
    residual_ms: float
    feasible: bool = False


def subset_indices(n_frames: int, size: int, interleaved: bool = True) -> list[np.ndarray]:
    """Cut ``n_frames`` frames into subsets of about ``size`` frames.

    Contiguous: consecutive windows (the last one absorbs the remainder). Interleaved: subset j
    takes frames j, j + n, j + 2n, ... with n = n_frames // size subsets, so every subset spans
    the whole grasp. The VSG is a strongly simplified hand (§8.3.1: "the modelling error due to
    the simplification of the hand structure"); on human data the best local parameters of a
    window differ between preshape and enclose, so contiguous subsets disagree and fail the
    20 % feasibility test, while interleaved subsets see the same movement with different
    samples of the noise.
    """
    size = max(3, min(size, n_frames))
    n_sub = max(1, n_frames // size)
    if interleaved:
        return [np.arange(j, n_frames, n_sub) for j in range(n_sub)]
    edges = np.linspace(0, n_frames, n_sub + 1).round().astype(int)
    return [np.arange(a, b) for a, b in zip(edges[:-1], edges[1:])]


@numba.njit(cache=True)
def _row_norms(S: np.ndarray, centre: np.ndarray) -> np.ndarray:
    out = np.empty(S.shape[0])
    for i in range(S.shape[0]):
        out[i] = np.sqrt(np.sum((S[i] - centre) ** 2))
    return out


@numba.njit(cache=True)
def _column_median(S: np.ndarray) -> np.ndarray:
    out = np.empty(S.shape[1])
    for j in range(S.shape[1]):
        out[j] = np.median(S[:, j])
    return out


@numba.njit(cache=True)
def fuse(solutions: np.ndarray, tolerance: float = 0.2, null_fraction: float = 0.05
         ) -> tuple[np.ndarray, np.ndarray]:
    """Discard infeasible subset solutions (m, 11) and fuse the rest by their mean (§6.3,
    §8.3.1).

    Returns (fused k, feasible mask). Null: |k_s| below ``null_fraction`` of the median norm;
    off: |k_s - mean| > tolerance |mean|, the mean re-taken over the survivors until stable.
    If nothing survives, the median of the not-null solutions is returned (all infeasible).
    """
    S = solutions
    norms = _row_norms(S, np.zeros(S.shape[1]))
    ok = norms > null_fraction * max(np.median(norms), 1e-12)
    if not ok.any():
        return _column_median(S), ok
    centre = _column_median(S[ok])
    keep = ok & (_row_norms(S, centre) <= tolerance * np.sqrt(np.sum(centre ** 2)))
    for _ in range(S.shape[0]):
        if not keep.any():
            return centre, keep
        mean = _column_mean(S[keep])
        new = ok & (_row_norms(S, mean) <= tolerance * np.sqrt(np.sum(mean ** 2)))
        if np.all(new == keep):
            break
        keep = new
    if not keep.any():
        return centre, keep
    return _column_mean(S[keep]), keep


@numba.njit(cache=True)
def _column_mean(S: np.ndarray) -> np.ndarray:
    out = np.zeros(S.shape[1])
    for i in range(S.shape[0]):
        out += S[i]
    return out / S.shape[0]


@numba.njit(cache=True)
def _scheme(columns: np.ndarray, order: np.ndarray, starts: np.ndarray, kappa: float,
            k_init: np.ndarray, draws: np.ndarray, n_first: int, n_samples: int, gamma: float,
            typical: np.ndarray, scales: np.ndarray, tls_iterations: int, lm_tolerance: float,
            epsilon: float, max_sweeps: int, delta: np.ndarray, max_outer: int,
            feasible_tolerance: float, null_fraction: float, weighted: bool):
    """Steps 2–7 of the scheme (module docstring) on the columns (T, 15, 23) of the frames
    ``order[starts[j]:starts[j + 1]]`` of each subset j, with the proximity samples taken in
    turn from ``draws`` (n_first x 11 for the first subset of the first pass, n_samples x 11
    for each other, group after group). Returns (fused k, the last pass's subset solutions
    (m, 11), sweeps, LM evaluations, mean squared residuals and feasible mask per subset,
    outer iterations, history (max_outer + 1, 11))."""
    n = _N
    n_cols = 2 * n + 1
    m = starts.shape[0] - 1
    k_global = k_init.copy()
    history = np.zeros((max_outer + 1, n))
    history[0] = k_global
    K = np.zeros((m, n))
    sweeps = np.zeros(m, dtype=np.int64)
    lm = np.zeros(m, dtype=np.int64)
    residual_ms = np.zeros(m)
    keep = np.zeros(m, dtype=np.bool_)
    residuals = np.zeros((order.shape[0], 15))
    used = 0
    outer = 0
    for outer in range(1, max_outer + 1):
        centre = k_global.copy()
        for j in range(m):
            frames = order[starts[j]:starts[j + 1]]
            M = np.ascontiguousarray(columns[frames]).reshape(frames.shape[0], 15 * n_cols)
            R = _reduced_factor(M, residuals[starts[j]:starts[j + 1]], weighted and outer > 1)
            n_draw = n_first if (outer == 1 and j == 0) else n_samples
            psi = draws[used:used + n_draw * n]
            used += n_draw * n
            psi_f = psi[:n_draw * _GROUP_HI[0]].reshape(n_draw, _GROUP_HI[0])
            psi_c = psi[n_draw * _GROUP_LO[1]:n_draw * _GROUP_HI[1]].reshape(n_draw, 2)
            psi_s = psi[n_draw * _GROUP_LO[2]:n_draw * _GROUP_HI[2]].reshape(n_draw, 2)
            K[j], sweeps[j], lm[j] = _solve_subset(
                R, centre, kappa, gamma, typical, scales, psi_f, psi_c, psi_s, tls_iterations,
                lm_tolerance, epsilon, max_sweeps, delta)
            r = M.reshape(-1, n_cols) @ coefficients(K[j])
            residual_ms[j] = np.mean(r ** 2)
            if outer == 1:
                centre = K[j].copy()  # first pass: sample around the preceding subset's estimate
        fused, keep = fuse(K, feasible_tolerance, null_fraction)
        change = np.sqrt(np.sum((fused - k_global) ** 2)) / max(np.sqrt(np.sum(k_global ** 2)), 1e-9)
        k_global = fused
        history[outer] = k_global
        if weighted:
            c = coefficients(k_global)
            for j in range(m):
                frames = order[starts[j]:starts[j + 1]]
                M = np.ascontiguousarray(columns[frames]).reshape(-1, n_cols)
                residuals[starts[j]:starts[j + 1]] = (M @ c).reshape(frames.shape[0], 15)
        if change < epsilon:
            break
    return k_global, K, sweeps, lm, residual_ms, keep, outer, history[:outer + 1]


# --------------------------------------------------------------------------- the scheme


@dataclass
class EstimationResult:
    k: np.ndarray
    """The fused parameter vector (11,), order ``grasp.vsg.PARAMETER_NAMES``."""
    subsets: list[SubsetResult]
    outer_iterations: int
    feasible_fraction: float
    residual_rms: float
    """RMS acceleration residual (m/s^2) of the fused estimate over all frames."""
    runtime_s: float
    history: list[list[float]] = field(default_factory=list)

    @property
    def lm_iterations(self) -> int:
        return sum(s.lm_iterations for s in self.subsets)

    def diagnostics(self) -> dict:
        return {"outer_iterations": self.outer_iterations,
                "feasible_fraction": self.feasible_fraction,
                "n_subsets": len(self.subsets),
                "lm_iterations": self.lm_iterations,
                "residual_rms": self.residual_rms,
                "runtime_s": self.runtime_s,
                "history": self.history,
                "subsets": [{"frames": list(s.frames), "k": s.k.tolist(), "sweeps": s.sweeps,
                             "lm_iterations": s.lm_iterations, "residual_ms": s.residual_ms,
                             "feasible": s.feasible} for s in self.subsets]}


@functools.cache
def _blas_controller() -> ThreadpoolController:
    return ThreadpoolController()


def single_blas_thread():
    """A context in which the BLAS libraries run on one thread (``threadpoolctl``).

    The scheme's linear algebra is on matrices of a few hundred entries, where a multi-threaded
    BLAS spends its time waking threads: on a machine loaded by other processes a 1665 x 11 SVD
    took 100 ms with OpenBLAS's threads and 0.7 ms with one. Estimation therefore runs with one
    BLAS thread, on one core as the thesis measures it. The controller is made once per
    process: ``threadpool_limits`` re-reads the process's loaded libraries on every entry,
    2.9 ms CPU in a learner process, 16 % of the whole scheme on a mocap-like demonstration."""
    return _blas_controller().limit(limits=1)


def estimate_parameters(obs: Observations, cfg: EstimationConfig | None = None,
                        k_init: np.ndarray | None = None) -> EstimationResult:
    """Run the estimation scheme of Ch 6 on a demonstration's observations (one BLAS thread)."""
    with single_blas_thread():
        return _estimate_parameters(obs, cfg, k_init)


def _estimate_parameters(obs: Observations, cfg: EstimationConfig | None,
                         k_init: np.ndarray | None) -> EstimationResult:
    cfg = cfg or EstimationConfig()
    t0 = time.perf_counter()
    ranges = subset_indices(obs.n_frames, cfg.subset_size, cfg.interleaved)
    starts = np.cumsum([0] + [len(idx) for idx in ranges])
    n_draws = cfg.n_samples_initial + (cfg.max_outer * len(ranges) - 1) * cfg.n_samples
    draws = np.random.default_rng(cfg.seed).standard_normal(n_draws * vsg.N_PARAMETERS)
    k_global, K, sweeps, lm, residual_ms, keep, outer, history = _scheme(
        np.ascontiguousarray(obs.columns), np.concatenate(ranges), starts, float(obs.kappa),
        np.array(cfg.initial if k_init is None else k_init, dtype=float), draws,
        int(cfg.n_samples_initial), int(cfg.n_samples), float(cfg.gamma),
        np.asarray(cfg.initial, dtype=float), np.asarray(cfg.sample_scale, dtype=float),
        int(cfg.tls_iterations), float(cfg.lm_tolerance), float(cfg.epsilon),
        int(cfg.max_sweeps), np.asarray(cfg.delta, dtype=float), int(cfg.max_outer),
        float(cfg.feasible_tolerance), float(cfg.null_fraction), bool(cfg.weighted))
    results = [SubsetResult((int(rg[0]), int(rg[-1])), K[j], int(sweeps[j]), int(lm[j]),
                            float(residual_ms[j]), bool(keep[j])) for j, rg in enumerate(ranges)]
    rms = float(np.sqrt(np.mean(obs.residual(k_global) ** 2)))
    return EstimationResult(k=k_global, subsets=results, outer_iterations=int(outer),
                            feasible_fraction=float(np.mean(keep)), residual_rms=rms,
                            runtime_s=time.perf_counter() - t0, history=history.tolist())


# --------------------------------------------------------------------------- derivatives

DERIVATIVE_WINDOW_MOCAP_S = 0.3
DERIVATIVE_WINDOW_STEREO_S = 0.5
"""Savitzky–Golay windows for the accelerations (s). Measured on the synthetic demonstrations
(0.5 mm noise at 100 Hz, 4 mm at 25 Hz): 0.15 s leaves accelerations with noise of the order
of the in-hand signal (0.16 m/s^2 rms); 0.3 s brings it to 0.03 m/s^2 at a signal bias below
0.06 m/s^2; at 25 Hz and 4 mm, 0.5 s gives 0.12 m/s^2."""


def derivative_window_s(dt: float) -> float:
    """The acceleration filter window for a sampling interval (mocap ≤ 20 ms, else stereo)."""
    return DERIVATIVE_WINDOW_MOCAP_S if dt <= 0.02 else DERIVATIVE_WINDOW_STEREO_S


def fingertip_derivatives(t: np.ndarray, x: np.ndarray, breaks: tuple[float, ...] = (),
                          window_s: float | None = None
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Positions, velocities and accelerations of (T, 5, 3) fingertips, piecewise between
    ``breaks`` (s): the VSG's acceleration jumps at Tpre, where the contact stiffness ramp
    restarts (Eq 4.25), so no filter may reach across it.

    ``window_s`` > 0: Savitzky–Golay smoothing and differentiation (``grasp.segment.smooth``),
    the choice for measured data (default window from ``smoothing_window_s``). ``window_s`` = 0:
    no smoothing, derivatives of the interpolating quintic spline, for noise-free (simulated)
    data whose fast start transients a smoothing window would blur.

    Also returns kappa = var(accel noise) / var(velocity noise) of the filter (1/s^2), the
    weight of the data correction (for the spline, that of the 5-frame cubic filter).
    """
    dt = float(np.median(np.diff(t)))
    w_s = derivative_window_s(dt) if window_s is None else float(window_s)
    edges = [0] + [int(np.searchsorted(t, b)) for b in breaks if t[0] < b < t[-1]] + [len(t)]
    out = [np.empty_like(x) for _ in range(3)]
    for lo, hi in zip(edges[:-1], edges[1:]):
        if hi - lo < 6:
            raise ValueError(f"{hi - lo} frames between breaks: too few to differentiate")
        if w_s > 0.0:
            for d in range(3):
                out[d][lo:hi] = smooth(x[lo:hi], dt, deriv=d, window_s=w_s)
        else:
            spline = make_interp_spline(t[lo:hi], x[lo:hi], k=5, axis=0)
            for d in range(3):
                out[d][lo:hi] = spline.derivative(d)(t[lo:hi]) if d else x[lo:hi]
    w = savgol_window(dt, w_s) if w_s > 0.0 else 5
    order = min(SAVGOL_POLYORDER, w - 1)
    c1 = savgol_coeffs(w, order, deriv=1, delta=dt)
    c2 = savgol_coeffs(w, order, deriv=2, delta=dt)
    kappa = float(np.sum(c2 ** 2) / np.sum(c1 ** 2))
    return out[0], out[1], out[2], kappa


# --------------------------------------------------------------------------- output-error refinement

REPRODUCTION_DT = 0.01
"""Control tick (s) of the reproduction that the refinement fits and the benchmark measures."""


def reproduce(geometry: vsg.VSGParameters, start: np.ndarray, t: np.ndarray,
              dt: float = REPRODUCTION_DT) -> np.ndarray:
    """The VSG's fingertip movement under the demonstrated conditions: from the demonstrated
    start configuration ``start`` (5, 3) at rest, over ``geometry.t_end``, with the
    demonstrated contacts (grasp-core's integrator, ``grasp.integrate.integrate_grasp``),
    sampled at the VSG times ``t`` (T,); (T, 5, 3) in the hand frame (m)."""
    from grasp.integrate import integrate_grasp

    traj = integrate_grasp(geometry, start, duration=geometry.t_end, dt=dt)
    flat = traj.fingertips.reshape(len(traj.times), 15)
    times = traj.times
    # linear interpolation of all 15 coordinates at once (np.interp's, held at the ends)
    t = np.asarray(t, dtype=float)
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    w = np.clip((t - times[i]) / (times[i + 1] - times[i]), 0.0, 1.0)[:, None]
    return ((1.0 - w) * flat[i] + w * flat[i + 1]).reshape(len(t), 5, 3)


REFINEMENT_K_MAX = 1000.0
"""Upper bound of a refined spring constant (1/s^2): ten times the stiffest Table 8.2 value,
so a constant the motion does not determine cannot run off (and the integrator's step count,
which grows with the stiffness, stays small)."""


REFINEMENT_PRIOR_WEIGHT = 2e-6
"""Weight (m^2) of the Tikhonov term that pulls log k towards log :data:`TYPICAL_K` (the same
for every grasp type) in the refinement: a log-normal prior. The reproduced motion determines
only some combinations of the eleven constants (the others change the deviation by
micrometres), and the constants span three orders of magnitude (finger springs about 1,
contact springs several hundred on a one-second grasp). The earlier Gaussian prior on sqrt(k)
charged a finger spring falling from 1 to 0, a change of its own size, no more than a contact
spring moving by 0.1 %: the weakly observed constants then went to 0 in some demonstrations of
a type and to several times their size in others (per-constant coefficients of variation up to
1.7, the type means 0.29–0.83). Stiffnesses are scale parameters; a prior on log k charges the
same relative deviation the same for every constant, and no constant collapses to 0 (the
bound :data:`REFINEMENT_K_MIN`).

Swept on the benchmark's demonstrations (``python -m bench.estimation``, seed 0: four
mocap-like demonstrations of each of the twelve types for the consistency, one mocap-like and
one stereo-like for the reproduction), with the preshape points fitted
(:data:`REFINEMENT_PRESHAPE_OFFSET_M`): at log-prior weights 1e-6 / 2e-6 / 5e-6 the worst
per-type coefficient of variation was 0.50 / 0.36 / 0.30 (mean 0.36 / 0.27 / 0.19), the mean
reproduction error 3.01 / 3.12 / 3.37 mm mocap-like (worst five-finger type 4.75 / 4.84 /
5.03) and 5.84 / 5.88 / 5.99 mm stereo-like. Before (the sqrt prior at 1e-6, the demonstrated
preshape points as they are): 0.83 (mean 0.60), 3.79 mm (worst 5.65) and 6.84 mm; the log
prior alone at 1e-6 / 2e-6 / 1e-5: 0.68 / 0.46 / 0.24, 3.51 / 3.71 / 4.50 mm. 2e-6 is the
largest of these weights at which every type reproduces better than before, mocap- and
stereo-like (at 5e-6 the spherical power is over 5 mm again, and three wraps are worse than
before)."""


REFINEMENT_K_MIN = 1e-3
"""Lower bound of a refined spring constant as a fraction of its typical size
(:data:`TYPICAL_K`): the log-normal prior of :data:`REFINEMENT_PRIOR_WEIGHT` needs k > 0, and
1e-3 of the typical size leaves a spring without noticeable effect (0.01–0.04 1/s^2)."""


REFINEMENT_PRESHAPE_OFFSET_M = 0.02
"""How far (m, per coordinate) the refinement may move each involved finger's preshape point
(§4.3.5) from where the geometry puts it, the demonstrated fingertip at Tpre
(``grasp.learn.with_demonstrated_preshape``). The zero-length preshape spring pulls a fingertip
straight towards that point, while a human fingertip reaches its Tpre position on a curved path
(the mocap-like spherical power's thumb first moves towards the object, then opens): the point
that best reproduces the motion lies off the demonstrated one (seed 0, the farthest point of
each grasp 6–22 mm mocap-like, 6–28 mm stereo-like; the mocap-like spherical power's thumb
22 mm, its reproduction 5.6 -> 4.8 mm, every type's better than with the demonstrated points).
§4.3.5 creates the preshape equilibrium "by adapting the spring lengths of the representation
to the underlying grasp example"; here by the refinement's output-error criterion."""


REFINEMENT_RAMP_RATES = (2.0, 60.0)
"""Bounds (1/s) of the refined stiffness ramp rates alpha of Eq 4.13/4.25, preshape and enclose
(``VSGParameters.preshape_ramp_rate``, ``ramp_rate``; 12/s before the refinement). §4.3.5 ends a
stage when its ramp has converged, so the rate belongs to the demonstrated stage: human fingers
close in the last third of the reach, faster than a ramp of 12/s restarted at Tpre lets a
contact spring pull (mocap-like, the refined enclose rates reach the upper bound on the wraps)."""


REFINEMENT_START_FLOOR = 0.1
"""The refinement starts no constant below this fraction of its typical size
(:data:`TYPICAL_K`). It works on theta = sqrt(k), and the reproduction depends on theta only
through k = theta^2 and the damping 2 theta: at theta = 0 its stiffness gradient vanishes, so a
constant the scheme put at 0 stays there. On the stereo-like tripod and pinch of seed 0 the
scheme's kc1 = 0 left the thumb behind (reproduction 14–15 mm, 10 mm from a floored start);
starts floored at 0.1, at 0.3 or from :data:`TYPICAL_K` alone end within 0.1 mm of each other
on all twelve types."""


def with_preshape_points(geometry: vsg.VSGParameters, points: np.ndarray, **changes
                         ) -> vsg.VSGParameters:
    """``geometry`` with the preshape points (§4.3.5, ``contact + l_i n_i``) of its involved
    fingers at ``points`` (5, 3): l_i the distance from the contact and n_i the direction to it
    (``VSGParameters.preshape_directions``); the uninvolved fingers' points at their contacts.
    ``changes``: other fields changed in the same copy (``VSGParameters.replace``)."""
    fingers = geometry.fingers_involved
    offset = np.asarray(points, dtype=float) - geometry.contacts
    lengths = np.where(fingers, np.linalg.norm(offset, axis=1), 0.0)
    directions = np.where(fingers[:, None], offset, 0.0)
    return geometry.replace(preshape_directions=directions, preshape_lengths=lengths, **changes)


@dataclass
class RefinementResult:
    vsg: vsg.VSGParameters
    """The refined instance: constants, (preshape, enclose) ramp rates alpha of Eq 4.25 (1/s)
    and preshape points."""
    preshape_offset_max_m: float
    """Largest distance (m) of a refined preshape point from its start."""
    rms_before_m: float
    """RMS fingertip deviation (m) of the reproduction with the scheme's estimate."""
    rms_after_m: float
    evaluations: int
    runtime_s: float

    def diagnostics(self) -> dict:
        return {"ramp_rates": [self.vsg.preshape_ramp_rate, self.vsg.ramp_rate],
                "preshape_offset_max_m": self.preshape_offset_max_m,
                "rms_before_m": self.rms_before_m, "rms_after_m": self.rms_after_m,
                "evaluations": self.evaluations, "runtime_s": self.runtime_s}


class _SecantJacobian:
    """Jacobian of the refinement's residual for ``scipy.optimize.least_squares``: forward
    differences (relative step ``rel_step``, stepping inwards at an upper bound) at the start
    and at every ``refresh``-th iterate, and in between Broyden's rank-one secant update
    ``J += (dr - J dz) dz^T / |dz|^2`` from every point the solver evaluated since the last
    iterate (accepted or not), as MINPACK's hybrid methods do. ``exact_rows``: a function
    giving the rows of the residual whose Jacobian is known in closed form, and their
    Jacobian; they overwrite the approximation."""

    def __init__(self, residual, upper: np.ndarray, rel_step: float, refresh: int, exact_rows):
        self.residual, self.upper, self.rel_step, self.refresh = residual, upper, rel_step, refresh
        self.exact_rows = exact_rows
        self.trials: list[tuple[np.ndarray, np.ndarray]] = []
        self.J: np.ndarray | None = None
        self.base: tuple[np.ndarray, np.ndarray] | None = None
        self.iterates = 0

    def fun(self, z: np.ndarray) -> np.ndarray:
        r = self.residual(z)
        self.trials.append((np.array(z), r))
        return r

    def __call__(self, z: np.ndarray) -> np.ndarray:
        r = next((rt for zt, rt in reversed(self.trials) if np.array_equal(zt, z)), None)
        if r is None:
            r = self.residual(z)
        if self.J is None or self.iterates % self.refresh == 0:
            J = np.empty((len(r), len(z)))
            for j in range(len(z)):
                h = self.rel_step * max(1.0, abs(z[j]))
                h = -h if z[j] + h > self.upper[j] else h
                zj = z.copy()
                zj[j] += h
                J[:, j] = (self.residual(zj) - r) / h
        else:
            J = self.J
            z_base, r_base = self.base
            for zt, rt in self.trials:
                dz = zt - z_base
                nn = dz @ dz
                if nn > 0.0:
                    J += np.outer(rt - r_base - J @ dz, dz / nn)
        rows, J_rows = self.exact_rows(z)
        J[rows] = J_rows
        self.J, self.base, self.trials = J, (np.array(z), r), []
        self.iterates += 1
        return J.copy()


def refine_by_reproduction(geometry: vsg.VSGParameters, x: np.ndarray, t: np.ndarray,
                           k0: np.ndarray, k_max: float = REFINEMENT_K_MAX,
                           prior: np.ndarray | None = None,
                           prior_weight: float = REFINEMENT_PRIOR_WEIGHT,
                           preshape_offset_m: float = REFINEMENT_PRESHAPE_OFFSET_M,
                           max_iterations: int = 18, tolerance: float = 1e-3,
                           jacobian_refresh: int = 2) -> RefinementResult:
    """Output-error refinement of the scheme's estimate ``k0``: the spring constants, the two
    stiffness ramp rates of Eq 4.25 (:data:`REFINEMENT_RAMP_RATES`) and the involved fingers'
    preshape points (within ``preshape_offset_m`` per coordinate of ``geometry``'s,
    :data:`REFINEMENT_PRESHAPE_OFFSET_M`) that minimise the
    deviation between the demonstrated in-hand fingertips ``x`` (T, 5, 3) at the VSG times
    ``t`` and the VSG's reproduction of them (:func:`reproduce`) on ``geometry``.

    The scheme of Ch 6 fits the accelerations of the model to the observed ones (an
    equation-error fit). Human fingertips do not move as the VSG does (§8.3.1: "the modelling
    error due to the simplification of the hand structure"), and with a model-structure error
    the equation-error optimum is biased: on the synthetic human demonstrations its constants
    reproduce the demonstration 12–31 mm off, while constants exist that do it far better
    (tripod 19 -> 7 mm; their acceleration error is 10–1000x larger). So the estimate is refined on
    what the primitive is for, the reproduced motion (the prediction-error step that follows
    an equation-error initialisation in system identification): a trust-region least-squares
    fit (``scipy.optimize.least_squares``) on theta = sqrt(k) within the bounds below, which
    makes the damping 2 sqrt(k) linear in the unknowns. The
    residual covers the involved fingertips (the deviation §8.3.1 reports; an uninvolved
    finger has no contact and follows the others), plus the Tikhonov term
    ``prior_weight |log k - log prior|^2 / 11`` (a log-normal prior, :data:`REFINEMENT_PRIOR_WEIGHT`;
    the thesis's Eq 6.38 regularises the scheme with a Tikhonov term too) within
    ``REFINEMENT_K_MIN * prior <= k <= k_max``. The scheme's estimate is the start
    (no constant below :data:`REFINEMENT_START_FLOOR` of its typical size), and the scheme's
    estimate (clipped to those bounds) is kept if the fit does not improve on it.

    The Jacobian (:class:`_SecantJacobian`) is taken by forward differences, one reproduction
    per unknown (up to 28), at the start and at every ``jacobian_refresh``-th iterate, and
    updated by Broyden's secant formula from the solver's own reproductions in between; the
    prior's rows are exact. ``max_iterations`` bounds the solver's reproductions (not counting
    the Jacobian's). On the benchmark's demonstrations (``python -m bench.estimation``, seed 0)
    a forward-difference Jacobian at every iterate and 12 iterations took 296 reproductions per
    grasp; refreshing it at every second of 18 iterations 214 (0.25 -> 0.19 s CPU in the same
    run), at the same reproduction (one mocap-like and one stereo-like demonstration of each
    type: mean 3.14 / 3.14 mm mocap-like, 5.88 / 5.89 mm stereo-like, every type within 0.3 mm)
    and consistency (tripod, pinch, spherical precision, prismatic wrap, four demonstrations
    each: coefficients of variation 0.34 / 0.36 / 0.21 / 0.38 before, 0.33 / 0.37 / 0.22 /
    0.36). Refreshing every third of 21 iterations (171 reproductions) reproduced as well but
    made the tripod's constants vary more (0.49), refreshing also after every rejected step
    did not help (0.39), and 8 iterations with a Jacobian at each left the mocap-like
    thumb-4-finger 0.8 mm worse."""
    t0 = time.perf_counter()
    x = np.asarray(x, dtype=float)
    fingers = geometry.fingers_involved
    count = [0]
    n_k = vsg.N_PARAMETERS
    k_prior = np.asarray(TYPICAL_K if prior is None else prior, dtype=float)
    log_k_prior = np.log(k_prior)
    w = np.sqrt(prior_weight / n_k)

    points0 = geometry.preshape_anchors
    n_off = 3 * int(fingers.sum())

    def instance(z: np.ndarray) -> vsg.VSGParameters:
        points = points0.copy()
        points[fingers] += z[n_k + 2:].reshape(-1, 3)
        return with_preshape_points(geometry, points, stiffness=z[:n_k] ** 2,
                                    preshape_ramp_rate=float(z[n_k]), ramp_rate=float(z[n_k + 1]))

    def residual(z: np.ndarray) -> np.ndarray:
        count[0] += 1
        rep = reproduce(instance(z), x[0], t)
        return np.concatenate([(rep - x)[:, fingers].ravel() / np.sqrt(len(t) * fingers.sum()),
                               w * (2.0 * np.log(z[:n_k]) - log_k_prior)])

    upper = np.sqrt(k_max)
    lo_theta = np.sqrt(REFINEMENT_K_MIN * k_prior)
    lo_rate, hi_rate = REFINEMENT_RAMP_RATES
    theta_scheme = np.clip(np.sqrt(np.maximum(np.asarray(k0, dtype=float), 0.0)), lo_theta, upper)
    theta0 = np.maximum(theta_scheme, np.sqrt(REFINEMENT_START_FLOOR * np.asarray(TYPICAL_K)))
    rates0 = np.clip([geometry.preshape_ramp_rate, geometry.ramp_rate], lo_rate, hi_rate)
    offsets0 = np.zeros(n_off)
    z_scheme = np.concatenate([theta_scheme, rates0, offsets0])
    z0 = np.concatenate([theta0, rates0, offsets0])
    lower = np.concatenate([lo_theta, [lo_rate, lo_rate], np.full(n_off, -preshape_offset_m)])
    upper_z = np.concatenate([np.full(n_k, upper), [hi_rate, hi_rate], np.full(n_off, preshape_offset_m)])
    n_dev = 3 * len(t) * int(fingers.sum())
    prior_rows = np.arange(n_dev, n_dev + n_k)

    def exact_rows(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The prior's rows: d (2 w log theta_j) / d theta_j = 2 w / theta_j."""
        J = np.zeros((n_k, len(z)))
        J[np.arange(n_k), np.arange(n_k)] = 2.0 * w / z[:n_k]
        return prior_rows, J

    jacobian = _SecantJacobian(residual, upper_z, 1e-3, jacobian_refresh, exact_rows)
    with single_blas_thread():
        r_scheme = residual(z_scheme)
        sol = least_squares(jacobian.fun, z0, jac=jacobian, bounds=(lower, upper_z), method="trf",
                            xtol=tolerance, ftol=tolerance, max_nfev=max_iterations)
    better = float(sol.fun @ sol.fun) < float(r_scheme @ r_scheme)
    z, r = (sol.x, sol.fun) if better else (z_scheme, r_scheme)
    offset_max = float(np.linalg.norm(z[n_k + 2:].reshape(-1, 3), axis=1).max(initial=0.0))
    return RefinementResult(vsg=instance(z), preshape_offset_max_m=offset_max,
                            rms_before_m=float(np.linalg.norm(r_scheme[:n_dev])),
                            rms_after_m=float(np.linalg.norm(r[:n_dev])),
                            evaluations=count[0], runtime_s=time.perf_counter() - t0)
