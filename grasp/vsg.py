"""Virtual Spring Grasp (VSG) model, thesis Ch 4.2-4.3.

Five fingertips are unit masses in the hand frame (origin = palm, the body b_s of §4.3.3).
Fingertip order everywhere: 0..4 = thumb, index, middle, ring, pinkie (thesis 1..5).
Three spring groups act on them:

* contact springs (§4.3.1, Eq 4.12-4.15, two-phase form Eq 4.25) pull fingertip i towards its
  contact point x_vc_i with the time-varying stiffness kc_i(t), critically damped (Eq 4.14);
  in preshape the equilibrium lies l = r_max - r outside the contact (§4.3.5);
* finger springs (§4.3.2, Eq 4.6, 4.16-4.19) link fingertip pairs with the connectivity of
  Eq 4.16 and equilibrium lengths from the final configuration (Eq 4.18);
* stabilisation springs (§4.3.3, Eq 4.20-4.22) anchor each fingertip to the palm, with limit
  springs that keep |x_i| inside [l_min_i, l_max_i] (Eq 4.21).

The total motion is Eq 4.26: x''_i = x''_f_i + x''_c_i + x''_s_i + f_e_i (unit masses, so
accelerations equal forces).  Every spring is critically damped, zeta = 2 sqrt(k) (Eq 4.5, r = 1),
with its damper acting along the spring, as in a physical spring-damper element: finger
springs damp the relative velocity along the pair axis, stabilisation springs the radial
velocity; the zero-length contact springs are isotropic and damp the full velocity (Eq 4.14).
Eq 4.6/4.20 print the dampers on the full velocity; that adds damping without stiffness
across every pre-tensioned spring, and the overdamped system then needs two to four times as
long to settle (slowest mode 0.5-1.7/s instead of 2.1-3.8/s for the five-finger Table 8.2 sets
on their reference grasps).

The force functions below are pure and broadcast over leading dimensions: positions and
velocities of shape (..., 5, 3) (e.g. (T, 5, 3) for all frames of a demonstration) give forces
of shape (..., 5, 3).  The ``*_spring_terms`` functions return, per spring, the parts that
multiply k and 2 sqrt(k), so that a force is linear in them; the estimator builds its
observation matrices (Eq 6.2-6.6) from these.

Readings of the thesis text that the equations leave open (documented once, here):

* Eq 4.12 and Eq 4.22 print the spring direction without normalisation and with a sign that
  would push a fingertip away from its contact; we use the restoring form of Eq 4.4/4.6,
  f = k (d - l) u with u the unit vector from the fingertip towards the anchor.
* The preshape contact spring (§4.3.5, l_vc = r_max - r) is realised as a zero-length spring to
  the preshape point x_vc_i + l_i n_i, n_i the unit vector from the object centre through the
  contact: this is the text's "repelling forces emanating from the object" (the fingertip
  waits l outside its contact).  A spring of rest length l around the contact point would have
  a whole sphere of equilibria, including points inside the object, which a fingertip coming
  from a closed hand reaches first.  A learned primitive may replace the radial n_i by one
  direction per finger (``VSGParameters.preshape_directions``), taken from the demonstration.
* Eq 4.13/4.25 print the ramp argument as (T - t), which would make the stiffness *fall* to 0
  at the stage end; the text says it rises monotonically and saturates at kc_i, which holds
  for the time elapsed in the stage.  We use the elapsed time: t - T0 in preshape,
  t - T_pre in enclose (the ramp restarts at T_pre, when the anchor moves to the contact).
  Each stage may have its own ramp rate (``preshape_ramp_rate``), since §4.3.5 ends a stage
  when its ramp has converged.
* Table 8.2's four scalar columns are read in the printed header order (kc1, ks1, kcvf, ksvf);
  the reasoning is in ``grasp.taxonomy``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

N_FINGERS = 5
THUMB = 0
FINGER_NAMES = ("thumb", "index", "middle", "ring", "pinkie")

#: Finger-spring pairs (i, j) in the order of the parameter vector: k12, k13, k14, k15, k23, k34, k45
#: (thesis 1-based), i.e. the non-zero upper triangle of the connectivity matrix K of Eq 4.16.
FINGER_SPRING_PAIRS: tuple[tuple[int, int], ...] = ((0, 1), (0, 2), (0, 3), (0, 4), (1, 2), (2, 3), (3, 4))
N_FINGER_SPRINGS = len(FINGER_SPRING_PAIRS)

#: Names of the 11 entries of the VSG parameter vector k (§4.3.5).
PARAMETER_NAMES: tuple[str, ...] = (
    "k12", "k13", "k14", "k15", "k23", "k34", "k45", "kc1", "kcvf", "ks1", "ksvf",
)
N_PARAMETERS = len(PARAMETER_NAMES)

_PAIR_I = np.array([p[0] for p in FINGER_SPRING_PAIRS])
_PAIR_J = np.array([p[1] for p in FINGER_SPRING_PAIRS])
#: Incidence matrix (7, 5): +1 at the first finger of a pair, -1 at the second.
FINGER_SPRING_INCIDENCE = np.zeros((N_FINGER_SPRINGS, N_FINGERS))
FINGER_SPRING_INCIDENCE[np.arange(N_FINGER_SPRINGS), _PAIR_I] = 1.0
FINGER_SPRING_INCIDENCE[np.arange(N_FINGER_SPRINGS), _PAIR_J] = -1.0

_EPS = 1e-12


# --------------------------------------------------------------------------- parameter vector


def finger_spring_stiffness(k: np.ndarray) -> np.ndarray:
    """The 7 finger-spring constants (k12 .. k45) of the parameter vector k (§4.3.5)."""
    return np.asarray(k, dtype=float)[..., :N_FINGER_SPRINGS]


def finger_spring_matrix(k: np.ndarray) -> np.ndarray:
    """The symmetric spring-constant matrix K of Eq 4.16 (5 x 5, zero where no spring)."""
    kf = finger_spring_stiffness(k)
    K = np.zeros((N_FINGERS, N_FINGERS))
    K[_PAIR_I, _PAIR_J] = kf
    K[_PAIR_J, _PAIR_I] = kf
    return K


def contact_spring_constants(k: np.ndarray, fingers_involved: np.ndarray) -> np.ndarray:
    """Per-finger saturated contact stiffness kc_i: kc1 for the thumb, kcvf for the virtual
    finger (kc2 = ... = kc5 = kcvf, §4.3.1), 0 for fingers not involved in the grasp."""
    k = np.asarray(k, dtype=float)
    kc = np.full(N_FINGERS, k[8])
    kc[THUMB] = k[7]
    return np.where(np.asarray(fingers_involved, dtype=bool), kc, 0.0)


def stabilisation_spring_constants(k: np.ndarray) -> np.ndarray:
    """Per-finger stabilisation stiffness ks_i: ks1 for the thumb, ksvf for the others (§4.3.3)."""
    k = np.asarray(k, dtype=float)
    ks = np.full(N_FINGERS, k[10])
    ks[THUMB] = k[9]
    return ks


def finger_spring_lengths(final_configuration: np.ndarray) -> np.ndarray:
    """Equilibrium finger-spring lengths l_ij = ||x_i(T) - x_j(T)|| (Eq 4.18), shape (..., 7)."""
    x = np.asarray(final_configuration, dtype=float)
    return np.linalg.norm(x[..., _PAIR_I, :] - x[..., _PAIR_J, :], axis=-1)


def stabilisation_spring_lengths(final_configuration: np.ndarray) -> np.ndarray:
    """Equilibrium stabilisation lengths l_s_i = ||x_i(T)|| (palm at the origin, §4.3.5)."""
    return np.linalg.norm(np.asarray(final_configuration, dtype=float), axis=-1)


# --------------------------------------------------------------------------- time-varying stiffness


def stiffness_ramp(elapsed: np.ndarray | float, ramp_rate: float) -> np.ndarray:
    """Gamma-shaped ramp 1 - (1 + a e + a^2 e^2 / 2) exp(-a e) of Eq 4.13, e = elapsed time >= 0.

    Rises monotonically from 0 to 1; ``ramp_rate`` a is in 1/s.
    """
    ae = ramp_rate * np.maximum(np.asarray(elapsed, dtype=float), 0.0)
    return 1.0 - (1.0 + ae + 0.5 * ae * ae) * np.exp(-ae)


# --------------------------------------------------------------------------- spring terms


def contact_spring_terms(
    x: np.ndarray, v: np.ndarray, anchors: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Parts of the zero-length contact-spring force (Eq 4.12, 4.15) per fingertip.

    Returns (elastic, damping) of shape (..., 5, 3) with
    f_c_i = kc_i(t) * elastic_i - 2 sqrt(kc_i(t)) * damping_i, elastic_i = a_i - x_i and
    damping_i = v_i; the anchor a_i is the contact point in enclose and the preshape point in
    preshape (``VSGParameters.contact_anchors``).
    """
    return np.asarray(anchors, dtype=float) - np.asarray(x, dtype=float), np.asarray(v, dtype=float)


def finger_spring_terms(
    x: np.ndarray, v: np.ndarray, lengths: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Parts of the finger-spring forces (Eq 4.6, 4.17) per spring and fingertip.

    Returns (elastic, damping) of shape (..., 7, 5, 3): the force of spring m on fingertip i is
    k_m * elastic[m, i] - 2 sqrt(k_m) * damping[m, i].  For the pair (i, j) of spring m with
    unit axis u = (x_i - x_j) / d_ij: elastic[m, i] = -(d_ij - l_ij) u and
    damping[m, i] = ((v_i - v_j) . u) u; the entries for j are the negatives (Eq 4.7), all
    other fingertips are zero.
    """
    x = np.asarray(x, dtype=float)
    v = np.asarray(v, dtype=float)
    diff = x[..., _PAIR_I, :] - x[..., _PAIR_J, :]
    d = np.linalg.norm(diff, axis=-1)
    unit = diff / np.maximum(d, _EPS)[..., None]
    pull = -(d - np.asarray(lengths, dtype=float))[..., None] * unit
    axial = np.sum(unit * (v[..., _PAIR_I, :] - v[..., _PAIR_J, :]), axis=-1)[..., None] * unit
    incidence = FINGER_SPRING_INCIDENCE[..., None]  # (7, 5, 1)
    return pull[..., :, None, :] * incidence, axial[..., :, None, :] * incidence


def stabilisation_spring_terms(
    x: np.ndarray, v: np.ndarray, lengths: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Parts of the stabilisation-spring force (Eq 4.20, without the limits of Eq 4.21).

    Returns (elastic, damping) of shape (..., 5, 3) with
    f_s_i = ks_i * elastic_i - 2 sqrt(ks_i) * damping_i, elastic_i = -(d_i - l_s_i) u_i,
    damping_i = (v_i . u_i) u_i, u_i = x_i / d_i, d_i = ||x_i||.
    """
    x = np.asarray(x, dtype=float)
    d = np.linalg.norm(x, axis=-1)
    unit = x / np.maximum(d, _EPS)[..., None]
    radial = np.sum(unit * np.asarray(v, dtype=float), axis=-1)[..., None] * unit
    return -(d - np.asarray(lengths, dtype=float))[..., None] * unit, radial


# --------------------------------------------------------------------------- spring forces


def contact_spring_forces(
    x: np.ndarray, v: np.ndarray, anchors: np.ndarray, stiffness: np.ndarray
) -> np.ndarray:
    """Contact-spring forces (Eq 4.12, 4.14, 4.15), critically damped; shape (..., 5, 3).

    ``stiffness`` is the current kc_i(t) per finger (0 for uninvolved fingers), ``anchors`` the
    current anchor points (contacts in enclose, preshape points in preshape).
    """
    elastic, damping = contact_spring_terms(x, v, anchors)
    k = np.asarray(stiffness, dtype=float)[..., None]
    return k * elastic - 2.0 * np.sqrt(k) * damping


def finger_spring_forces(
    x: np.ndarray, v: np.ndarray, stiffness: np.ndarray, lengths: np.ndarray
) -> np.ndarray:
    """Net finger-spring force on each fingertip (Eq 4.17, 4.19), critically damped; (..., 5, 3).

    ``stiffness`` holds the 7 constants k12 .. k45 (order ``FINGER_SPRING_PAIRS``).
    """
    x = np.asarray(x, dtype=float)
    v = np.asarray(v, dtype=float)
    k = np.asarray(stiffness, dtype=float)
    diff = x[..., _PAIR_I, :] - x[..., _PAIR_J, :]
    d = np.linalg.norm(diff, axis=-1)
    unit = diff / np.maximum(d, _EPS)[..., None]
    rel_v = v[..., _PAIR_I, :] - v[..., _PAIR_J, :]
    axial_v = np.sum(unit * rel_v, axis=-1)
    pair_force = -(
        k * (d - np.asarray(lengths, dtype=float)) + 2.0 * np.sqrt(k) * axial_v
    )[..., None] * unit
    return np.einsum("mi,...mc->...ic", FINGER_SPRING_INCIDENCE, pair_force)


def stabilisation_spring_forces(
    x: np.ndarray,
    v: np.ndarray,
    stiffness: np.ndarray,
    lengths: np.ndarray,
    length_min: np.ndarray,
    length_max: np.ndarray,
    limit_stiffness: float,
) -> np.ndarray:
    """Stabilisation-spring forces to the palm with length limits (Eq 4.20-4.22); (..., 5, 3).

    The limit term f_es_i of Eq 4.21 acts only while ||x_i|| is outside [l_min_i, l_max_i]: a
    spring of constant stiffness ``limit_stiffness`` towards the violated limit, plus the
    stabilisation damping 2 sqrt(ks_i) once more.  All terms act radially (see module doc).
    """
    x = np.asarray(x, dtype=float)
    v = np.asarray(v, dtype=float)
    ks = np.asarray(stiffness, dtype=float)
    d = np.linalg.norm(x, axis=-1)
    clipped = np.clip(d, length_min, length_max)
    outside = d != clipped
    unit = x / np.maximum(d, _EPS)[..., None]
    radial_v = np.sum(unit * v, axis=-1)
    zeta = 2.0 * np.sqrt(ks) * (1.0 + outside)
    return -(ks * (d - np.asarray(lengths, dtype=float)) + limit_stiffness * (d - clipped) + zeta * radial_v)[..., None] * unit


# --------------------------------------------------------------------------- grip geometry


def virtual_finger(fingertips: np.ndarray, fingers_involved: np.ndarray) -> np.ndarray:
    """Position of the virtual finger: mean of the involved non-thumb fingertips, (..., 3)."""
    f = np.asarray(fingertips, dtype=float)
    mask = np.asarray(fingers_involved, dtype=bool).copy()
    mask[THUMB] = False
    if not mask.any():
        raise ValueError("the grasp involves no finger besides the thumb")
    return f[..., mask, :].mean(axis=-2)


def grip_aperture(fingertips: np.ndarray, fingers_involved: np.ndarray) -> np.ndarray:
    """Grip aperture: distance from the thumb to the virtual finger (m), shape (...)."""
    f = np.asarray(fingertips, dtype=float)
    return np.linalg.norm(f[..., THUMB, :] - virtual_finger(f, fingers_involved), axis=-1)


def grip_centre(fingertips: np.ndarray, fingers_involved: np.ndarray) -> np.ndarray:
    """Midpoint between the thumb and the virtual finger, (..., 3)."""
    f = np.asarray(fingertips, dtype=float)
    return 0.5 * (f[..., THUMB, :] + virtual_finger(f, fingers_involved))


# --------------------------------------------------------------------------- parameter object


def _array(value: Any, shape: tuple[int, ...], name: str, *, nonnegative: bool = False) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: not a numeric array ({exc})") from None
    if arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    if nonnegative and np.any(arr < 0):
        raise ValueError(f"{name}: must be non-negative, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def _positive(value: Any, name: str, *, allow_zero: bool = False) -> float:
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: not a number: {value!r}") from None
    if not math.isfinite(f) or f < 0 or (f == 0 and not allow_zero):
        raise ValueError(f"{name}: must be a finite {'non-negative' if allow_zero else 'positive'} number, got {value!r}")
    return f


@dataclass(frozen=True, eq=False)
class VSGParameters:
    """A complete VSG instance: parameter vector k plus the geometry it acts on (hand frame, metres).

    stiffness              k = (k12, k13, k14, k15, k23, k34, k45, kc1, kcvf, ks1, ksvf), §4.3.5
    fingers_involved       (5,) bool; uninvolved fingers get contact stiffness 0 (§4.3.1)
    contacts               (5, 3) contact points x_vc (final grasp configuration); for an
                           uninvolved finger its final fingertip position (no contact spring,
                           kc = 0, but its spring lengths follow it in ``grasp.adapt``)
    finger_lengths         (7,) finger-spring lengths l_ij (Eq 4.18)
    stabilisation_lengths  (5,) stabilisation lengths l_s_i (||x_i(T)||)
    stabilisation_min/max  (5,) limit lengths l_min_s_i < l_max_s_i of Eq 4.21 (embodiment)
    preshape_lengths       (5,) contact-spring length r_max - r during preshape (Eq 4.25)
    object_centre          (3,) object centre v_m in the hand frame (preshape direction, Eq 7.9)
    preshape_directions    (5, 3) or None: per-finger unit direction n_i of the preshape point
                           x_vc_i + l_i n_i; None: radial, from the object centre through the
                           contact (§4.3.5). §4.3.5 creates the preshape equilibrium "by
                           adapting the spring lengths of the representation to the underlying
                           grasp example"; a learned primitive takes each finger's direction
                           from the demonstrated preshape (a human hand does not open radially
                           about one point, ``grasp.learn.with_demonstrated_preshape``). Stored
                           normalised (a zero row stays zero: the preshape point is the contact)
    t_pre, t_end           end of preshape and of enclose (s), 0 < t_pre < t_end
    ramp_rate              alpha of the stiffness ramp Eq 4.13 in enclose (1/s)
    preshape_ramp_rate     alpha in preshape (1/s); None: the same as ``ramp_rate``.  §4.3.5:
                           "the end of each grasp stage is reached once kvc(t) converged", so
                           a longer stage may ramp more slowly
    limit_stiffness        ks of the limit springs, Eq 4.21
    contact_scale          factor on the contact stiffness (sc = u s after §8.4.2; 1 = as learned)
    volar                  the grasp uses palm contact (Virtual Contact Strip, §4.3.4)
    grasp_type             canonical grasp-type id (``grasp.taxonomy``) or None
    """

    stiffness: np.ndarray
    fingers_involved: np.ndarray
    contacts: np.ndarray
    finger_lengths: np.ndarray
    stabilisation_lengths: np.ndarray
    stabilisation_min: np.ndarray
    stabilisation_max: np.ndarray
    preshape_lengths: np.ndarray
    object_centre: np.ndarray
    t_pre: float
    t_end: float
    preshape_directions: np.ndarray | None = None
    ramp_rate: float = 12.0
    preshape_ramp_rate: float | None = None
    limit_stiffness: float = 200.0
    contact_scale: float = 1.0
    volar: bool = False
    grasp_type: str | None = None
    _kc: np.ndarray = field(init=False, repr=False)
    _preshape_anchors: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        set_("stiffness", _array(self.stiffness, (N_PARAMETERS,), "stiffness", nonnegative=True))
        fi = np.asarray(self.fingers_involved)
        if fi.shape != (N_FINGERS,) or fi.dtype.kind not in "biu" or not np.all((fi == 0) | (fi == 1)):
            raise ValueError(f"fingers_involved: expected 5 booleans, got {self.fingers_involved!r}")
        fi = fi.astype(bool)
        fi.setflags(write=False)
        set_("fingers_involved", fi)
        set_("contacts", _array(self.contacts, (N_FINGERS, 3), "contacts"))
        set_("finger_lengths", _array(self.finger_lengths, (N_FINGER_SPRINGS,), "finger_lengths", nonnegative=True))
        set_("stabilisation_lengths", _array(self.stabilisation_lengths, (N_FINGERS,), "stabilisation_lengths", nonnegative=True))
        set_("stabilisation_min", _array(self.stabilisation_min, (N_FINGERS,), "stabilisation_min", nonnegative=True))
        set_("stabilisation_max", _array(self.stabilisation_max, (N_FINGERS,), "stabilisation_max", nonnegative=True))
        if np.any(self.stabilisation_min >= self.stabilisation_max):
            raise ValueError("stabilisation_min must be smaller than stabilisation_max for every finger")
        set_("preshape_lengths", _array(self.preshape_lengths, (N_FINGERS,), "preshape_lengths", nonnegative=True))
        set_("object_centre", _array(self.object_centre, (3,), "object_centre"))
        set_("t_pre", _positive(self.t_pre, "t_pre"))
        set_("t_end", _positive(self.t_end, "t_end"))
        if not self.t_pre < self.t_end:
            raise ValueError(f"t_pre ({self.t_pre}) must be smaller than t_end ({self.t_end})")
        set_("ramp_rate", _positive(self.ramp_rate, "ramp_rate"))
        set_("preshape_ramp_rate", self.ramp_rate if self.preshape_ramp_rate is None
             else _positive(self.preshape_ramp_rate, "preshape_ramp_rate"))
        set_("limit_stiffness", _positive(self.limit_stiffness, "limit_stiffness", allow_zero=True))
        set_("contact_scale", _positive(self.contact_scale, "contact_scale"))
        if not isinstance(self.volar, (bool, np.bool_)):
            raise ValueError(f"volar: expected a bool, got {self.volar!r}")
        set_("volar", bool(self.volar))
        if self.grasp_type is not None:
            from grasp.taxonomy import grasp_type as _lookup

            _lookup(self.grasp_type)  # raises ValueError for unknown ids
        kc = self.contact_scale * contact_spring_constants(self.stiffness, self.fingers_involved)
        kc.setflags(write=False)
        set_("_kc", kc)
        if self.preshape_directions is not None:
            set_("preshape_directions", _array(self.preshape_directions, (N_FINGERS, 3), "preshape_directions"))
        outward = self.contacts - self.object_centre if self.preshape_directions is None \
            else np.array(self.preshape_directions)
        norm = np.linalg.norm(outward, axis=1, keepdims=True)
        norm = np.where(np.abs(norm - 1.0) < 1e-12, 1.0, norm)  # unit rows stay bit-identical (JSON)
        outward = np.where(norm > _EPS, outward / np.maximum(norm, _EPS), 0.0)
        if self.preshape_directions is not None:
            outward.setflags(write=False)
            set_("preshape_directions", outward)
        anchors = self.contacts + self.preshape_lengths[:, None] * outward
        anchors.setflags(write=False)
        set_("_preshape_anchors", anchors)

    # ---- derived quantities
    @property
    def contact_constants(self) -> np.ndarray:
        """Saturated contact stiffness per finger, kc_i * contact_scale (0 if not involved)."""
        return self._kc

    @property
    def stabilisation_constants(self) -> np.ndarray:
        """Stabilisation stiffness per finger (ks1, ksvf, ksvf, ksvf, ksvf)."""
        return stabilisation_spring_constants(self.stiffness)

    @property
    def finger_constants(self) -> np.ndarray:
        """The 7 finger-spring constants k12 .. k45."""
        return finger_spring_stiffness(self.stiffness)

    def contact_stiffness(self, t: np.ndarray | float) -> np.ndarray:
        """kc_i(t) of Eq 4.25 per finger at VSG time(s) t (s); shape t.shape + (5,)."""
        t = np.asarray(t, dtype=float)
        ramp = np.where(
            t < self.t_pre,
            stiffness_ramp(t, self.preshape_ramp_rate),
            stiffness_ramp(t - self.t_pre, self.ramp_rate),
        )
        return ramp[..., None] * self._kc

    @property
    def preshape_anchors(self) -> np.ndarray:
        """Preshape points x_vc_i + l_i n_i, l_i outside each contact, n_i away from the object
        centre or along ``preshape_directions``."""
        return self._preshape_anchors

    def contact_anchors(self, t: np.ndarray | float) -> np.ndarray:
        """Anchor of each contact spring at VSG time(s) t: preshape points before t_pre, the
        contact points after (§4.3.5, Eq 4.25); shape t.shape + (5, 3)."""
        pre = (np.asarray(t, dtype=float) < self.t_pre)[..., None, None]
        return np.where(pre, self._preshape_anchors, self.contacts)

    def replace(self, **changes: Any) -> "VSGParameters":
        """A copy with some fields changed (validated again)."""
        fields = {name: getattr(self, name) for name in _FIELDS}
        fields.update(changes)
        return VSGParameters(**fields)

    # ---- construction from a final grasp configuration
    @classmethod
    def from_final_configuration(
        cls,
        stiffness: np.ndarray,
        final_configuration: np.ndarray,
        fingers_involved: np.ndarray,
        *,
        stabilisation_min: np.ndarray,
        stabilisation_max: np.ndarray,
        preshape_lengths: np.ndarray | float,
        t_pre: float,
        t_end: float,
        contacts: np.ndarray | None = None,
        object_centre: np.ndarray | None = None,
        **options: Any,
    ) -> "VSGParameters":
        """Build a VSG whose spring lengths come from the final fingertip configuration x(T).

        Finger-spring lengths follow Eq 4.18, stabilisation lengths are ||x_i(T)||; the contact
        points default to x(T) (contacts and final fingertips coincide at the grasp, §4.3.1).
        The object centre defaults to the midpoint between the thumb and the virtual finger
        (mean of the other involved fingertips) at the grasp, the diameter axis of §8.1.2.
        """
        final = _array(final_configuration, (N_FINGERS, 3), "final_configuration")
        pre = np.broadcast_to(np.asarray(preshape_lengths, dtype=float), (N_FINGERS,))
        if object_centre is None:
            object_centre = grip_centre(final if contacts is None else contacts, fingers_involved)
        return cls(
            stiffness=stiffness,
            fingers_involved=fingers_involved,
            contacts=final if contacts is None else contacts,
            finger_lengths=finger_spring_lengths(final),
            stabilisation_lengths=stabilisation_spring_lengths(final),
            stabilisation_min=stabilisation_min,
            stabilisation_max=stabilisation_max,
            preshape_lengths=pre,
            object_centre=object_centre,
            t_pre=t_pre,
            t_end=t_end,
            **options,
        )

    # ---- serialisation to plain JSON types
    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON representation (lists, floats, bools, str); inverse of ``from_dict``."""
        out: dict[str, Any] = {}
        for name in _FIELDS:
            value = getattr(self, name)
            out[name] = value.tolist() if isinstance(value, np.ndarray) else value
        out["parameter_names"] = list(PARAMETER_NAMES)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "VSGParameters":
        """Rebuild from ``to_dict`` output; raises ValueError on missing or unknown keys."""
        if not isinstance(data, dict):
            raise ValueError(f"VSG parameters must be a mapping, got {type(data).__name__}")
        data = dict(data)
        names = data.pop("parameter_names", list(PARAMETER_NAMES))
        if list(names) != list(PARAMETER_NAMES):
            raise ValueError(f"parameter_names {names} do not match {list(PARAMETER_NAMES)}")
        unknown = set(data) - set(_FIELDS)
        if unknown:
            raise ValueError(f"unknown VSG parameter keys: {sorted(unknown)}")
        return cls(**data)

    def to_json(self) -> str:
        return json.dumps(self.to_dict())

    @classmethod
    def from_json(cls, text: str) -> "VSGParameters":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"VSG parameters: invalid JSON ({exc})") from None
        return cls.from_dict(data)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, VSGParameters):
            return NotImplemented
        return self.to_dict() == other.to_dict()


_FIELDS = (
    "stiffness", "fingers_involved", "contacts", "finger_lengths", "stabilisation_lengths",
    "stabilisation_min", "stabilisation_max", "preshape_lengths", "object_centre", "t_pre", "t_end",
    "preshape_directions", "ramp_rate", "preshape_ramp_rate",
    "limit_stiffness", "contact_scale", "volar", "grasp_type",
)


# --------------------------------------------------------------------------- total motion


def vsg_acceleration(
    x: np.ndarray,
    v: np.ndarray,
    t: float,
    params: VSGParameters,
    external: np.ndarray | None = None,
    contact: np.ndarray | None = None,
) -> np.ndarray:
    """Total fingertip acceleration of Eq 4.26 at VSG time t (s); x, v of shape (5, 3), or
    (T, 5, 3) with t of shape (T,) for all frames of a trajectory at once.

    x''_i = x''_f_i (finger springs) + x''_c_i (contact springs) + x''_s_i (stabilisation)
    + f_e_i (``external``, (5, 3) or None).  ``contact`` replaces the contact-spring term, e.g.
    with the Virtual Contact Strip force of Eq 4.24 for volar grasps.
    """
    if contact is None:
        contact = contact_spring_forces(x, v, params.contact_anchors(t), params.contact_stiffness(t))
    acc = (
        finger_spring_forces(x, v, params.finger_constants, params.finger_lengths)
        + contact
        + stabilisation_spring_forces(
            x, v, params.stabilisation_constants, params.stabilisation_lengths,
            params.stabilisation_min, params.stabilisation_max, params.limit_stiffness,
        )
    )
    if external is not None:
        acc = acc + external
    return acc
