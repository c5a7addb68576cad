"""Grasp taxonomy (Cutkosky 1989) and the thesis's reference VSG parameter sets (Table 8.2).

``GRASP_TYPES`` holds all 16 Cutkosky grasps with power/precision, volar/non-volar (palm
contact) and the fingers involved (0..4 = thumb, index, middle, ring, pinkie).  Twelve of them
carry the spring constants of thesis Table 8.2 (canonical ids of DESIGN/HELPERS).

Reading of Table 8.2.  Each row gives four scalars and the 7-vector k_f.  The four scalar
columns are read in the order of the printed header, (kc1, ks1, kcvf, ksvf) (thesis kc0, ks0,
kcvf, ksvf with 0 = thumb), and k_f = (k12, k13, k14, k15, k23, k34, k45) as in §4.3.5 (its
first four entries are the thumb springs, which the text calls dominant).  The alternative
order (kc1, kcvf, ks1, ksvf), which follows the parameter vector, was rejected: it would give
the virtual finger contact constants at the estimator's lower bound 1.00 (circular power,
adducted wrap), which leaves the virtual finger nearly without an attractor and contradicts
§8.3 ("fingertips involved in the grasping tasks are aligned with their contact positions");
with the header order the value 1.00 falls on thumb stabilisation springs instead, and the
thumb constants exceed the virtual finger's in 20 of 24 comparisons, as the text says they
generally do.  "1,00" in the circular-disk row is read as 1.00.

Time unit.  Table 8.2 gives no time unit.  The constants are paired here with a reference
timeline of 8 time units (``REFERENCE_T_END``, preshape ending at two thirds, where §8.4.2 puts
the maximum aperture): the slowest mode of the Table 8.2 systems decays at about 2/s, and 8 s
is the shortest round timeline on which every set settles onto its contacts (< 1 mm) by T_end.
Executing over another duration is a temporal scaling (``grasp.integrate``): a 2 s grasp runs
the same motion four times faster.  The stiffness ramp (Eq 4.13) converges to 99 % at the end
of preshape and within the first third of enclose (§4.3.5: "the end of each grasp stage is
reached once kvc(t) converged to the saturated value").

Preshape length.  l = r_max - r (§4.3.5) with r the reference object's radius and r_max = 80 mm,
half the largest thumb-to-finger aperture of an adult hand (about 160 mm).

``reference_parameters`` builds a full VSG instance for a type from a canonical contact layout on
its reference object in a reference human hand (hand frame: origin at the centre of the
knuckle line, the middle finger's MCP joint, which is the palm body b_s of §4.3.3; x the palm
normal towards the object, y across the hand from the index to the pinkie side, z along the
middle finger; metres).  It is a deterministic, documented geometry for tests, defaults
and benchmarks, not a model of any particular demonstration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grasp.vsg import N_FINGERS, VSGParameters

ALL_FINGERS = (True, True, True, True, True)


@dataclass(frozen=True)
class GraspType:
    """One Cutkosky (1989) grasp.  ``cutkosky_number`` follows his figure (1..16)."""

    id: str
    name: str
    cutkosky_number: int
    power: bool
    volar: bool
    fingers_involved: tuple[bool, bool, bool, bool, bool]
    stiffness: tuple[float, ...] | None = None  # Table 8.2, order of grasp.vsg.PARAMETER_NAMES

    @property
    def precision(self) -> bool:
        return not self.power

    @property
    def has_reference_parameters(self) -> bool:
        return self.stiffness is not None


def _k(kc1: float, ks1: float, kcvf: float, ksvf: float, kf: tuple[float, ...]) -> tuple[float, ...]:
    """Table 8.2 row (kc1, ks1, kcvf, ksvf, k_f) -> parameter vector k = (k12..k45, kc1, kcvf, ks1, ksvf)."""
    assert len(kf) == 7
    return (*kf, kc1, kcvf, ks1, ksvf)


_TYPES = (
    GraspType("heavy_power_wrap", "Large diameter heavy wrap", 1, True, True, ALL_FINGERS,
              _k(51.41, 13.44, 32.69, 11.68, (1.00, 1.00, 1.00, 20.00, 1.00, 5.79, 1.00))),
    GraspType("small_diameter_heavy_wrap", "Small diameter heavy wrap", 2, True, True, ALL_FINGERS),
    GraspType("medium_precision_wrap", "Medium wrap", 3, True, True, ALL_FINGERS,
              _k(111.22, 38.69, 88.54, 6.00, (1.00, 1.00, 1.00, 44.48, 1.00, 1.00, 1.00))),
    GraspType("adducted_wrap", "Adducted thumb", 4, True, True, ALL_FINGERS,
              _k(79.84, 1.00, 27.07, 18.04, (37.29, 23.47, 11.23, 32.75, 1.00, 30.50, 8.89))),
    GraspType("prismatic_wrap", "Light tool (prismatic wrap)", 5, True, True, ALL_FINGERS,
              _k(34.95, 18.60, 39.37, 1.77, (16.74, 18.27, 1.00, 6.41, 1.00, 1.00, 14.70))),
    GraspType("thumb_4_finger", "Thumb-4 finger", 6, False, False, ALL_FINGERS,
              _k(45.97, 6.28, 37.22, 1.50, (1.00, 2.94, 16.12, 16.97, 1.09, 12.18, 1.00))),
    GraspType("thumb_3_finger", "Thumb-3 finger", 7, False, False, (True, True, True, True, False),
              _k(38.80, 7.20, 35.43, 1.70, (11.14, 21.41, 30.33, 11.72, 3.69, 7.23, 1.00))),
    GraspType("thumb_2_finger", "Thumb-2 finger", 8, False, False, (True, True, True, False, False)),
    GraspType("pinch", "Thumb-index finger (pinch)", 9, False, False, (True, True, False, False, False),
              _k(222.72, 14.74, 138.04, 7.01, (57.26, 122.52, 107.08, 75.41, 6.43, 1.00, 1.00))),
    GraspType("circular_power", "Power disk", 10, True, True, ALL_FINGERS,
              _k(75.22, 1.00, 31.70, 2.54, (7.10, 10.98, 9.51, 25.02, 6.19, 5.74, 21.81))),
    GraspType("spherical_power", "Power sphere", 11, True, True, ALL_FINGERS,
              _k(41.00, 21.50, 31.40, 3.44, (9.61, 15.99, 13.59, 29.66, 1.00, 1.00, 1.00))),
    GraspType("circular_disk", "Precision disk", 12, False, False, ALL_FINGERS,
              _k(41.00, 3.59, 31.40, 3.44, (9.61, 15.99, 13.59, 29.67, 1.00, 1.00, 1.00))),
    GraspType("spherical_precision", "Precision sphere", 13, False, False, ALL_FINGERS,
              _k(40.00, 5.96, 31.03, 5.03, (11.42, 20.75, 24.92, 36.47, 1.30, 1.00, 1.39))),
    GraspType("tripod", "Tripod", 14, False, False, (True, True, True, False, False),
              _k(17.21, 28.04, 18.93, 2.08, (1.00, 1.00, 11.08, 16.23, 1.00, 1.00, 1.00))),
    GraspType("platform", "Platform (non-prehensile)", 15, True, True, (False, True, True, True, True)),
    GraspType("lateral_pinch", "Lateral pinch", 16, True, False, (True, True, False, False, False)),
)

#: All 16 Cutkosky grasp types by id.
GRASP_TYPES: dict[str, GraspType] = {g.id: g for g in _TYPES}

#: The twelve types of Table 8.2, in the table's row order.
TABLE_8_2_TYPES: tuple[str, ...] = (
    "spherical_power", "circular_power", "heavy_power_wrap", "medium_precision_wrap",
    "adducted_wrap", "prismatic_wrap", "spherical_precision", "circular_disk",
    "thumb_4_finger", "thumb_3_finger", "tripod", "pinch",
)


def grasp_type(type_id: str) -> GraspType:
    """The grasp type with this id; ValueError for an unknown id."""
    try:
        return GRASP_TYPES[type_id]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown grasp type {type_id!r}; known: {', '.join(sorted(GRASP_TYPES))}"
        ) from None


def reference_stiffness(type_id: str) -> np.ndarray:
    """The Table 8.2 parameter vector k (11,) of a grasp type; ValueError if it has none."""
    g = grasp_type(type_id)
    if g.stiffness is None:
        raise ValueError(f"grasp type {type_id!r} has no Table 8.2 parameter set")
    return np.array(g.stiffness)


# --------------------------------------------------------------------------- reference geometry

#: Reference timeline paired with the Table 8.2 constants (s); preshape ends at 2/3 of it.
REFERENCE_T_END = 8.0
REFERENCE_T_PRE = 16.0 / 3.0
#: Stiffness ramp rate alpha of Eq 4.13 on that timeline (1/s): in enclose, and in preshape
#: the rate at which the ramp reaches 99 % (1 - 43.3 exp(-8.4)) exactly at T_pre.
REFERENCE_RAMP_RATE = 6.0
REFERENCE_PRESHAPE_RAMP_RATE = 8.4 / REFERENCE_T_PRE

#: Half the largest thumb-to-finger aperture of the reference hand (r_max of §4.3.5), m.
REFERENCE_R_MAX = 0.080

#: Fingertip distance range from the hand-frame origin allowed by the limit springs of Eq 4.21
#: (m).  Wider than a human hand's reach, so that every reference grasp adapted to the
#: benchmark's scales (s = 0.5 .. 1.5, objects up to 171 mm) stays inside the limits.
REFERENCE_STABILISATION_MIN = np.array([0.010, 0.040, 0.040, 0.040, 0.040])
REFERENCE_STABILISATION_MAX = np.array([0.100, 0.145, 0.145, 0.145, 0.145])

#: Relaxed start posture of the reference hand: fingers lightly flexed, thumb tip near the index
#: tip (the usual start posture of reach-to-grasp studies), m, hand frame.
REFERENCE_START = np.array([
    [0.055, -0.030, 0.025],
    [0.050, -0.025, 0.050],
    [0.045, -0.002, 0.055],
    [0.042, 0.020, 0.050],
    [0.040, 0.040, 0.040],
])

#: Final position of a finger not involved in the grasp: curled towards the palm, m.
_CURLED = np.array([
    [0.045, -0.035, -0.005],
    [0.045, -0.025, 0.015],
    [0.045, -0.002, 0.017],
    [0.045, 0.020, 0.013],
    [0.042, 0.040, 0.007],
])

# Per layout: object shape, diameter (m), object centre (hand frame, m), and per finger the
# contact direction from the object centre as (angle in the x-z plane from +z towards +x (rad),
# y offset as a fraction of the radius).  Sphere contacts are projected onto the surface.
_LAYOUTS: dict[str, tuple[str, float, tuple[float, float, float], tuple[tuple[float, float], ...]]] = {
    # volar wraps: object against the palm, cylinder axis along y, thumb wraps from -z
    "heavy_power_wrap": ("cylinder", 0.090, (0.050, 0.010, 0.015),
                         ((-2.0, -0.40), (0.75, -0.28), (0.65, 0.0), (0.55, 0.26), (0.45, 0.50))),
    "medium_precision_wrap": ("cylinder", 0.060, (0.040, 0.010, 0.020),
                              ((-2.0, -0.50), (0.95, -0.42), (0.85, 0.0), (0.75, 0.40), (0.65, 0.75))),
    "adducted_wrap": ("cylinder", 0.050, (0.035, 0.010, 0.025),
                      ((-1.6, -0.90), (1.0, -0.50), (0.9, 0.0), (0.8, 0.48), (0.7, 0.90))),
    "prismatic_wrap": ("cylinder", 0.114, (0.060, 0.010, 0.005),
                       ((-1.9, -0.30), (0.75, -0.22), (0.65, 0.0), (0.55, 0.21), (0.45, 0.40))),
    "circular_power": ("disc", 0.100, (0.055, 0.005, 0.010),
                       ((-2.0, -0.30), (0.6, -0.35), (0.4, 0.0), (0.2, 0.35), (0.0, 0.60))),
    "spherical_power": ("sphere", 0.090, (0.050, 0.005, 0.015),
                        ((-2.0, -0.35), (0.7, -0.40), (0.6, 0.0), (0.5, 0.40), (0.35, 0.70))),
    # non-volar precision grasps: object held off the palm by the fingertips
    "spherical_precision": ("sphere", 0.060, (0.070, 0.000, 0.000),
                            ((-2.6, -0.30), (0.3, -0.55), (0.2, 0.0), (0.05, 0.50), (-0.2, 0.80))),
    "circular_disk": ("disc", 0.070, (0.070, 0.000, 0.000),
                      ((-2.6, -0.30), (0.3, -0.55), (0.2, 0.0), (0.05, 0.50), (-0.2, 0.80))),
    "thumb_4_finger": ("box", 0.060, (0.070, 0.005, 0.005),
                       ((-2.7, -0.20), (0.3, -0.75), (0.3, -0.25), (0.3, 0.25), (0.3, 0.75))),
    "thumb_3_finger": ("box", 0.055, (0.070, 0.000, 0.005),
                       ((-2.7, -0.20), (0.3, -0.60), (0.3, 0.0), (0.3, 0.60), (0.0, 0.0))),
    "tripod": ("sphere", 0.045, (0.070, -0.010, 0.010),
               ((-2.7, -0.20), (0.35, -0.45), (0.25, 0.45), (0.0, 0.0), (0.0, 0.0))),
    "pinch": ("box", 0.025, (0.070, -0.020, 0.015),
              ((-2.8, -0.10), (0.3, -0.10), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))),
}


@dataclass(frozen=True)
class ReferenceGrasp:
    """Canonical geometry of a grasp type on its reference object (hand frame, metres)."""

    grasp_type: str
    shape: str
    diameter: float
    object_centre: np.ndarray
    final_configuration: np.ndarray  # (5, 3): contacts of involved fingers, curled others
    start: np.ndarray  # (5, 3) start fingertip positions


def reference_grasp(type_id: str) -> ReferenceGrasp:
    """The canonical contact layout of a Table 8.2 type on its reference object (s = 1)."""
    g = grasp_type(type_id)
    if type_id not in _LAYOUTS:
        raise ValueError(f"grasp type {type_id!r} has no reference layout")
    shape, diameter, centre, dirs = _LAYOUTS[type_id]
    r = diameter / 2.0
    c = np.array(centre)
    final = _CURLED.copy()
    for i, (angle, y_frac) in enumerate(dirs):
        if not g.fingers_involved[i]:
            continue
        y = y_frac * r
        radial = np.sqrt(max(r * r - y * y, 0.0)) if shape == "sphere" else r
        final[i] = c + np.array([radial * np.sin(angle), y, radial * np.cos(angle)])
    return ReferenceGrasp(type_id, shape, diameter, c, final, REFERENCE_START.copy())


def reference_parameters(type_id: str) -> VSGParameters:
    """A VSG instance with the Table 8.2 constants of ``type_id`` on its reference grasp.

    Spring lengths follow the final configuration (Eq 4.18); the preshape contact length is
    r_max - r (§4.3.5) with the reference hand's r_max and the reference object's radius.
    """
    g = grasp_type(type_id)
    ref = reference_grasp(type_id)
    preshape = np.where(g.fingers_involved, max(REFERENCE_R_MAX - ref.diameter / 2.0, 0.0), 0.0)
    return VSGParameters.from_final_configuration(
        reference_stiffness(type_id),
        ref.final_configuration,
        np.array(g.fingers_involved),
        stabilisation_min=REFERENCE_STABILISATION_MIN,
        stabilisation_max=REFERENCE_STABILISATION_MAX,
        preshape_lengths=preshape,
        object_centre=ref.object_centre,
        t_pre=REFERENCE_T_PRE,
        t_end=REFERENCE_T_END,
        ramp_rate=REFERENCE_RAMP_RATE,
        preshape_ramp_rate=REFERENCE_PRESHAPE_RAMP_RATE,
        volar=g.volar,
        grasp_type=type_id,
    )


assert len(GRASP_TYPES) == 16 and all(t in GRASP_TYPES for t in TABLE_8_2_TYPES)
assert all(len(g.fingers_involved) == N_FINGERS for g in _TYPES)
