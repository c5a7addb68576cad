"""Fixed-step RK4 integration of the coupled grasp system (thesis §4.5, Eq 4.26-4.31, §7.5).

``GraspIntegrator`` integrates, in one state, the canonical phase (Eq 4.30), the hand position
DMP (Eq 4.27/4.28), the orientation quaternion DMP and the VSG fingertips (Eq 4.26), coupled by
the phase (Eq 4.31) and optionally by the hand-object distance (Eq 7.10).  It advances one
control tick at a time (``step``), with inputs that may change between ticks (new goal, new
object position, external forces, measured hand-object distance), or runs a whole trajectory
(``run``); both go through the same compiled RK4 kernel, so stepping tick by tick gives the
same numbers as a whole run.

Temporal scaling.  A VSG instance is defined on its own reference timeline (``t_pre``,
``t_end``); executing it over ``duration`` seconds scales time by kappa = duration / t_end:
stiffness by 1/kappa^2 and damping by 1/kappa (still critically damped), the stiffness
schedule follows the phase.  External forces are physical accelerations (m/s^2).

The kernel is compiled with numba (the per-step work is ~100 scalar operations on 44 numbers,
which numpy would spend on call overhead); ``grasp.vsg`` holds the same equations as broadcast
numpy functions and the tests check that both agree.  ``rk4_step`` is the plain RK4 step used
for the stand-alone DMP roll-outs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numba
import numpy as np

from grasp.coupling import vsg_time_from_phase
from grasp.dmp import DEFAULT_ALPHA, DMP, QuaternionDMP, finite_array
from grasp.vcs import VirtualContactStrip
from grasp.vsg import FINGER_SPRING_PAIRS, N_FINGERS, VSGParameters


def rk4_step(f: Callable[[float, np.ndarray], np.ndarray], t: float, y: np.ndarray, dt: float) -> np.ndarray:
    """One classical Runge-Kutta step of y' = f(t, y)."""
    k1 = f(t, y)
    k2 = f(t + 0.5 * dt, y + 0.5 * dt * k1)
    k3 = f(t + 0.5 * dt, y + 0.5 * dt * k2)
    k4 = f(t + dt, y + dt * k3)
    return y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


# --------------------------------------------------------------------------- state layout
S, XH, VH, Q, ETA, XF, VF = 0, 1, 4, 7, 11, 14, 29
STATE_SIZE = 44
_PAIRS = np.array(FINGER_SPRING_PAIRS, dtype=np.int64)


@numba.njit(cache=True)
def _qmul(a0, a1, a2, a3, b0, b1, b2, b3):
    return (
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )


@numba.njit(cache=True)
def _forcing(s, weights, centres, widths, out):
    total = 0.0
    n = centres.shape[0]
    for d in range(out.shape[0]):
        out[d] = 0.0
    for i in range(n):
        psi = math.exp(-widths[i] * (s - centres[i]) ** 2)
        total += psi
        for d in range(out.shape[0]):
            out[d] += weights[d, i] * psi
    scale = s / max(total, 1e-300)
    for d in range(out.shape[0]):
        out[d] *= scale


@numba.njit(cache=True)
def _derivative(y, dy, fv, arrays, inputs, ext, buf3, acc):
    """Time derivative of the grasp state.

    fv: scalars (tau, alpha, kappa, t_end, t_pre, ramp, limit_k, Kp, Dp, Kq, Dq, has_hand,
        has_orient, coupling_gain, point_contacts, preshape_ramp)
    arrays: (contacts, kc, pre_anchor, kf, lf, ks, ls, lmin, lmax, pairs,
             wp, cp, hp, wq, cq, hq)
    inputs: (goal_pos(3), goal_quat(4), coupling_target(3), distance_override(1))
    """
    tau, alpha, kappa, t_end, t_pre, ramp = fv[0], fv[1], fv[2], fv[3], fv[4], fv[5]
    limit_k, Kp, Dp, Kq, Dq = fv[6], fv[7], fv[8], fv[9], fv[10]
    has_hand, has_orient, cgain, point_contacts = fv[11], fv[12], fv[13], fv[14]
    preshape_ramp = fv[15]
    (contacts, kc, pre_anchor, kf, lf, ks, ls, lmin, lmax, pairs, wp, cp, hp, wq, cq, hq) = arrays
    s = y[S]
    dy[S] = -alpha * s / tau
    # ---- hand position DMP (Eq 4.27, 4.28)
    for d in range(3):
        dy[XH + d] = 0.0
        dy[VH + d] = 0.0
    if has_hand > 0.5:
        _forcing(s, wp, cp, hp, buf3)
        for d in range(3):
            dy[XH + d] = y[VH + d] / tau
            dy[VH + d] = (Kp * (inputs[d] - y[XH + d]) - Dp * y[VH + d] + buf3[d]) / tau
    # ---- orientation quaternion DMP
    for d in range(4):
        dy[Q + d] = 0.0
    for d in range(3):
        dy[ETA + d] = 0.0
    if has_orient > 0.5:
        q0, q1, q2, q3 = y[Q], y[Q + 1], y[Q + 2], y[Q + 3]
        e0, e1, e2 = y[ETA], y[ETA + 1], y[ETA + 2]
        w0, w1, w2, w3 = _qmul(0.0, e0, e1, e2, q0, q1, q2, q3)
        dy[Q] = 0.5 * w0 / tau
        dy[Q + 1] = 0.5 * w1 / tau
        dy[Q + 2] = 0.5 * w2 / tau
        dy[Q + 3] = 0.5 * w3 / tau
        # rotation vector 2 log(g * conj(q)), shortest way
        r0, r1, r2, r3 = _qmul(inputs[3], inputs[4], inputs[5], inputs[6], q0, -q1, -q2, -q3)
        if r0 < 0.0:
            r0, r1, r2, r3 = -r0, -r1, -r2, -r3
        nv = math.sqrt(r1 * r1 + r2 * r2 + r3 * r3)
        fac = 2.0 * math.atan2(nv, r0) / nv if nv > 1e-12 else 2.0
        _forcing(s, wq, cq, hq, buf3)
        dy[ETA] = (Kq * fac * r1 - Dq * e0 + buf3[0]) / tau
        dy[ETA + 1] = (Kq * fac * r2 - Dq * e1 + buf3[1]) / tau
        dy[ETA + 2] = (Kq * fac * r3 - Dq * e2 + buf3[2]) / tau
    # ---- VSG (Eq 4.26) in physical time: stiffness / kappa^2, damping / kappa
    u = -t_end * math.log(max(s, 1e-300)) / alpha  # VSG reference time from the phase (Eq 4.31)
    preshape = u < t_pre
    e = u if preshape else u - t_pre
    ae = (preshape_ramp if preshape else ramp) * max(e, 0.0)
    ramp_value = 1.0 - (1.0 + ae + 0.5 * ae * ae) * math.exp(-ae)
    k2 = 1.0 / (kappa * kappa)
    k1 = 1.0 / kappa
    # distance coupling (Eq 7.10)
    dist = inputs[10]
    if dist < 0.0:
        dist = 0.0
        for d in range(3):
            dist += (y[XH + d] - inputs[7 + d]) ** 2
        dist = math.sqrt(dist)
    for i in range(5):
        b = XF + 3 * i
        for d in range(3):
            dy[b + d] = y[VF + 3 * i + d]
    acc[:, :] = 0.0
    for i in range(5):
        xi = y[XF + 3 * i: XF + 3 * i + 3]
        vi = y[VF + 3 * i: VF + 3 * i + 3]
        # zero-length contact spring to its anchor (Eq 4.12-4.15, 4.25), isotropic damping
        kct = kc[i] * ramp_value
        if kct > 0.0 and point_contacts > 0.5:
            anchor = pre_anchor if preshape else contacts
            sc = kct * k2
            zc = 2.0 * math.sqrt(kct) * k1
            for d in range(3):
                acc[i, d] += sc * (anchor[i, d] - xi[d]) - zc * vi[d]
        # distance coupling (Eq 7.10): away from the contact, proportional to d_g
        if cgain > 0.0 and dist > 0.0 and kc[i] > 0.0:
            dx0 = xi[0] - contacts[i, 0]
            dx1 = xi[1] - contacts[i, 1]
            dx2 = xi[2] - contacts[i, 2]
            dd = max(math.sqrt(dx0 * dx0 + dx1 * dx1 + dx2 * dx2), 1e-12)
            mag = cgain * kc[i] / kc[0] * dist * k2 / dd
            acc[i, 0] += mag * dx0
            acc[i, 1] += mag * dx1
            acc[i, 2] += mag * dx2
        # stabilisation spring with limits (Eq 4.20-4.22), radial critical damping
        r = math.sqrt(xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2])
        rr = max(r, 1e-12)
        ux, uy, uz = xi[0] / rr, xi[1] / rr, xi[2] / rr
        radial_v = ux * vi[0] + uy * vi[1] + uz * vi[2]
        zs = 2.0 * math.sqrt(ks[i]) * k1
        mag = ks[i] * k2 * (r - ls[i]) + zs * radial_v
        if r > lmax[i]:
            mag += limit_k * k2 * (r - lmax[i]) + zs * radial_v
        elif r < lmin[i]:
            mag += limit_k * k2 * (r - lmin[i]) + zs * radial_v
        acc[i, 0] -= mag * ux
        acc[i, 1] -= mag * uy
        acc[i, 2] -= mag * uz
    # finger springs (Eq 4.6, 4.16-4.19), axial critical damping
    for m in range(pairs.shape[0]):
        i, j = pairs[m, 0], pairs[m, 1]
        d0 = y[XF + 3 * i] - y[XF + 3 * j]
        d1 = y[XF + 3 * i + 1] - y[XF + 3 * j + 1]
        d2 = y[XF + 3 * i + 2] - y[XF + 3 * j + 2]
        dd = max(math.sqrt(d0 * d0 + d1 * d1 + d2 * d2), 1e-12)
        u0, u1, u2 = d0 / dd, d1 / dd, d2 / dd
        rv = (
            u0 * (y[VF + 3 * i] - y[VF + 3 * j])
            + u1 * (y[VF + 3 * i + 1] - y[VF + 3 * j + 1])
            + u2 * (y[VF + 3 * i + 2] - y[VF + 3 * j + 2])
        )
        mag = kf[m] * k2 * (dd - lf[m]) + 2.0 * math.sqrt(kf[m]) * k1 * rv
        acc[i, 0] -= mag * u0
        acc[i, 1] -= mag * u1
        acc[i, 2] -= mag * u2
        acc[j, 0] += mag * u0
        acc[j, 1] += mag * u1
        acc[j, 2] += mag * u2
    for i in range(5):
        for d in range(3):
            dy[VF + 3 * i + d] = acc[i, d] + ext[i, d]


@numba.njit(cache=True)
def _rk4_ticks(y, n_ticks, dt, substeps, fv, arrays, inputs, ext_seq, out):
    """Advance ``n_ticks`` control ticks of length dt, each in ``substeps`` RK4 steps, with the
    external force of tick k held constant (ext_seq[k]); stores the state after each tick."""
    h = dt / substeps
    n = y.shape[0]
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    buf3 = np.empty(3)
    acc = np.empty((5, 3))
    for tick in range(n_ticks):
        ext = ext_seq[tick]
        for _ in range(substeps):
            _derivative(y, k1, fv, arrays, inputs, ext, buf3, acc)
            for i in range(n):
                tmp[i] = y[i] + 0.5 * h * k1[i]
            _derivative(tmp, k2, fv, arrays, inputs, ext, buf3, acc)
            for i in range(n):
                tmp[i] = y[i] + 0.5 * h * k2[i]
            _derivative(tmp, k3, fv, arrays, inputs, ext, buf3, acc)
            for i in range(n):
                tmp[i] = y[i] + h * k3[i]
            _derivative(tmp, k4, fv, arrays, inputs, ext, buf3, acc)
            for i in range(n):
                y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            qn = math.sqrt(y[Q] ** 2 + y[Q + 1] ** 2 + y[Q + 2] ** 2 + y[Q + 3] ** 2)
            for i in range(4):
                y[Q + i] /= qn
        for i in range(n):
            out[tick, i] = y[i]


# --------------------------------------------------------------------------- public API


@dataclass(frozen=True)
class GraspTrajectory:
    """Result of a run: samples at the control ticks, including the initial state.

    times (T,) s; phase (T,); hand_position (T, 3); hand_orientation (T, 4) (w, x, y, z);
    fingertips (T, 5, 3) and fingertip_velocities (T, 5, 3) in the hand frame (m, m/s).
    """

    times: np.ndarray
    phase: np.ndarray
    hand_position: np.ndarray
    hand_orientation: np.ndarray
    fingertips: np.ndarray
    fingertip_velocities: np.ndarray

    @classmethod
    def from_states(cls, times: np.ndarray, states: np.ndarray) -> "GraspTrajectory":
        return cls(
            times=times,
            phase=states[:, S].copy(),
            hand_position=states[:, XH:XH + 3].copy(),
            hand_orientation=states[:, Q:Q + 4].copy(),
            fingertips=states[:, XF:XF + 15].reshape(-1, 5, 3).copy(),
            fingertip_velocities=states[:, VF:VF + 15].reshape(-1, 5, 3).copy(),
        )


class GraspIntegrator:
    """RK4 integration of phase + hand DMP + orientation DMP + VSG over ``duration`` seconds.

    vsg            the VSG instance (its own reference timeline is scaled to ``duration``)
    fingertips     start fingertip positions (5, 3), hand frame; they start at rest
    hand, orientation  optional DMPs for the hand approach; their ``start`` is the start pose,
                   their ``duration`` is set to ``duration``
    dt             control tick (s); ``substeps`` RK4 steps per tick (default: enough for
                   stability of the stiffest spring at this tick)
    coupling_gain  gain of the distance coupling of Eq 7.10 (1/s^2 on the VSG timeline);
                   None switches it off, "default" uses kc_1 (``grasp.coupling``)
    strip          a Virtual Contact Strip (volar grasps, §4.3.4) that replaces the point
                   contact springs; its force is evaluated once per control tick from the
                   state at the tick's start and held during the tick (operator splitting)

    The VSG parameters and the DMP weights are read once, here; goals change through
    ``set_hand_goal`` and the measured hand-object distance through
    ``set_hand_object_distance``, between any two ticks.
    """

    def __init__(
        self,
        vsg: VSGParameters,
        fingertips: np.ndarray,
        *,
        duration: float,
        hand: DMP | None = None,
        orientation: QuaternionDMP | None = None,
        dt: float = 0.01,
        substeps: int | None = None,
        coupling_gain: float | str | None = None,
        strip: VirtualContactStrip | None = None,
    ) -> None:
        if not isinstance(vsg, VSGParameters):
            raise ValueError("vsg must be a VSGParameters instance")
        for name, value in (("duration", duration), ("dt", dt)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        if hand is not None and hand.n_dims != 3:
            raise ValueError("the hand DMP must have 3 dimensions")
        self.vsg = vsg
        self.duration = float(duration)
        self.dt = float(dt)
        self.kappa = self.duration / vsg.t_end
        self.hand = hand
        self.orientation = orientation
        if strip is not None and not isinstance(strip, VirtualContactStrip):
            raise ValueError("strip must be a VirtualContactStrip")
        self.strip = strip
        alphas = {d.alpha for d in (hand, orientation) if d is not None}
        if len(alphas) > 1:
            raise ValueError("hand and orientation DMPs must share one canonical alpha")
        self.alpha = alphas.pop() if alphas else DEFAULT_ALPHA
        for dmp in (hand, orientation):
            if dmp is not None:
                dmp.duration = self.duration
        if coupling_gain == "default":
            gain = float(vsg.contact_constants[0])
        elif coupling_gain is None:
            gain = 0.0
        else:
            gain = float(coupling_gain)
            if not (math.isfinite(gain) and gain >= 0):
                raise ValueError(f"coupling_gain must be non-negative, got {coupling_gain!r}")
        if gain > 0 and vsg.contact_constants[0] <= 0:
            raise ValueError("distance coupling needs a positive thumb contact constant")
        self.coupling_gain = gain
        if substeps is None:
            substeps = self._stable_substeps()
        if not isinstance(substeps, int) or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        self.substeps = substeps
        self._arrays = self._pack_arrays()
        self._inputs = np.zeros(11)
        self._inputs[10] = -1.0
        self._inputs[3] = 1.0
        if hand is not None:
            self._inputs[0:3] = hand.goal
            self._inputs[7:10] = hand.goal
        if orientation is not None:
            self._inputs[3:7] = orientation.goal
        self._fv = self._pack_scalars()
        self.reset(fingertips)

    # ---- set-up
    def _stable_substeps(self) -> int:
        """RK4 substeps so that a bound on the largest decay rate (the sum of all damping
        rates acting on one fingertip) times the step stays below 2.5; RK4 is stable to
        about 2.78 on the negative real axis."""
        p = self.vsg
        total = np.zeros(N_FINGERS)
        kc = p.contact_constants * (1.0 + (self.coupling_gain > 0))
        total += 2 * np.sqrt(kc) + 2 * np.sqrt(p.stabilisation_constants) * 2
        for m, (i, j) in enumerate(FINGER_SPRING_PAIRS):
            z = 2 * np.sqrt(p.finger_constants[m])
            total[i] += 2 * z
            total[j] += 2 * z
        rate = (total.max() + math.sqrt(p.limit_stiffness)) / self.kappa
        for dmp in (self.hand, self.orientation):
            if dmp is not None:
                rate = max(rate, dmp.damping / self.duration)
        return max(1, int(math.ceil(rate * self.dt / 2.5)))

    def _pack_arrays(self) -> tuple:
        p = self.vsg
        def basis(dmp, n_dims):
            if dmp is None:
                return np.zeros((n_dims, 1)), np.zeros(1), np.ones(1)
            return dmp.weights.astype(float).copy(), dmp.centres.copy(), dmp.widths.copy()
        wp, cp, hp = basis(self.hand, 3)
        wq, cq, hq = basis(self.orientation, 3)
        return (
            np.ascontiguousarray(p.contacts), p.contact_constants.copy(), np.ascontiguousarray(p.preshape_anchors),
            p.finger_constants.copy(), p.finger_lengths.copy(), p.stabilisation_constants.copy(),
            p.stabilisation_lengths.copy(), p.stabilisation_min.copy(), p.stabilisation_max.copy(),
            _PAIRS, wp, cp, hp, wq, cq, hq,
        )

    def _pack_scalars(self) -> np.ndarray:
        p, h, o = self.vsg, self.hand, self.orientation
        return np.array([
            self.duration, self.alpha, self.kappa, p.t_end, p.t_pre, p.ramp_rate, p.limit_stiffness,
            h.stiffness if h else 0.0, h.damping if h else 0.0,
            o.stiffness if o else 0.0, o.damping if o else 0.0,
            1.0 if h else 0.0, 1.0 if o else 0.0, self.coupling_gain,
            0.0 if self.strip is not None else 1.0, p.preshape_ramp_rate,
        ])

    def reset(self, fingertips: np.ndarray) -> None:
        """Back to t = 0: phase 1, DMPs at their start, fingertips at ``fingertips`` at rest."""
        x = finite_array(fingertips, (N_FINGERS, 3), "fingertips")
        y = np.zeros(STATE_SIZE)
        y[S] = 1.0
        y[Q] = 1.0
        if self.hand is not None:
            y[XH:XH + 3] = self.hand.start
        if self.orientation is not None:
            y[Q:Q + 4] = self.orientation.start
        y[XF:XF + 15] = x.ravel()
        self._state = y
        self.tick = 0

    # ---- inputs
    def set_hand_goal(self, position: np.ndarray | None = None, orientation: np.ndarray | None = None) -> None:
        """New DMP goal (grasp pose); the coupling target follows the position goal."""
        if position is not None:
            if self.hand is None:
                raise ValueError("no hand DMP to take a position goal")
            self.hand.set_goal(position)
            self._inputs[0:3] = self.hand.goal
            self._inputs[7:10] = self.hand.goal
        if orientation is not None:
            if self.orientation is None:
                raise ValueError("no orientation DMP to take an orientation goal")
            self.orientation.set_goal(orientation)
            self._inputs[3:7] = self.orientation.goal

    def set_hand_object_distance(self, distance: float | None) -> None:
        """Measured hand-object distance d_g (m) for Eq 7.10, e.g. from visual servoing;
        None computes it from the DMP hand position and the position goal."""
        if distance is None:
            self._inputs[10] = -1.0
            return
        d = float(distance)
        if not (math.isfinite(d) and d >= 0):
            raise ValueError(f"distance must be a finite non-negative number, got {distance!r}")
        self._inputs[10] = d

    # ---- state
    @property
    def time(self) -> float:
        return self.tick * self.dt

    @property
    def phase(self) -> float:
        return float(self._state[S])

    @property
    def fingertips(self) -> np.ndarray:
        return self._state[XF:XF + 15].reshape(5, 3).copy()

    @property
    def fingertip_velocities(self) -> np.ndarray:
        return self._state[VF:VF + 15].reshape(5, 3).copy()

    @property
    def hand_position(self) -> np.ndarray:
        return self._state[XH:XH + 3].copy()

    @property
    def hand_orientation(self) -> np.ndarray:
        return self._state[Q:Q + 4].copy()

    @property
    def vsg_time(self) -> float:
        """VSG reference time reached by the phase (Eq 4.31)."""
        return float(vsg_time_from_phase(self.phase, self.vsg.t_end, self.alpha))

    # ---- integration
    def strip_force(self) -> np.ndarray:
        """Virtual Contact Strip force (5, 3) in m/s^2 at the current state (zero without strip)."""
        if self.strip is None:
            return np.zeros((N_FINGERS, 3))
        stiffness = self.vsg.contact_stiffness(self.vsg_time) / self.kappa**2
        return self.strip.forces(self.fingertips, self.fingertip_velocities, stiffness)

    def _advance(self, n_ticks: int, ext: np.ndarray, out: np.ndarray) -> None:
        if self.strip is None:
            _rk4_ticks(self._state, n_ticks, self.dt, self.substeps, self._fv, self._arrays,
                       self._inputs, ext, out)
        else:
            for k in range(n_ticks):
                tick_ext = (ext[k] + self.strip_force())[None]
                _rk4_ticks(self._state, 1, self.dt, self.substeps, self._fv, self._arrays,
                           self._inputs, tick_ext, out[k:k + 1])
        self.tick += n_ticks

    def step(self, external: np.ndarray | None = None) -> np.ndarray:
        """Advance one control tick; ``external`` (5, 3) m/s^2 acts during this tick.
        Returns the fingertip positions (5, 3) after the tick."""
        ext = np.zeros((1, N_FINGERS, 3)) if external is None else finite_array(external, (N_FINGERS, 3), "external")[None]
        self._advance(1, ext, np.empty((1, STATE_SIZE)))
        return self.fingertips

    def run(self, n_ticks: int | None = None, external: np.ndarray | None = None) -> GraspTrajectory:
        """Advance ``n_ticks`` ticks (default: to the end of ``duration``) with the current
        inputs; ``external`` (n_ticks, 5, 3) m/s^2 per tick.  Returns the samples of this run,
        starting with the current state."""
        if n_ticks is None:
            n_ticks = max(int(round(self.duration / self.dt)) - self.tick, 0)
        if not isinstance(n_ticks, (int, np.integer)) or n_ticks < 0:
            raise ValueError(f"n_ticks must be a non-negative integer, got {n_ticks!r}")
        ext = (
            np.zeros((n_ticks, N_FINGERS, 3))
            if external is None
            else finite_array(external, (n_ticks, N_FINGERS, 3), "external")
        )
        states = np.empty((n_ticks + 1, STATE_SIZE))
        states[0] = self._state
        times = self.dt * (self.tick + np.arange(n_ticks + 1))
        self._advance(int(n_ticks), np.ascontiguousarray(ext), states[1:])
        return GraspTrajectory.from_states(times, states)


def integrate_grasp(
    vsg: VSGParameters,
    fingertips: np.ndarray,
    *,
    duration: float,
    dt: float = 0.01,
    hand: DMP | None = None,
    orientation: QuaternionDMP | None = None,
    external: np.ndarray | None = None,
    coupling_gain: float | str | None = None,
    strip: VirtualContactStrip | None = None,
) -> GraspTrajectory:
    """Convenience: a whole grasp from rest at ``fingertips`` over ``duration`` seconds."""
    integrator = GraspIntegrator(vsg, fingertips, duration=duration, dt=dt, hand=hand,
                                 orientation=orientation, coupling_gain=coupling_gain, strip=strip)
    return integrator.run(external=external)
