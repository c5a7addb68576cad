"""One-shot learning of a grasp primitive from one demonstration (thesis Ch 5.4, Ch 6, §7.3.2).

:func:`learn_primitive` is what the learner service calls:

demonstration → validation and gap filling (``grasp.demo``) → smoothing and hand frame
(Eq 5.23 with the hand markers, Eq 5.24 otherwise; ``grasp.handframe``) → segmentation
(Tstart, Tpre, Tend by Eq 5.25/5.26/5.27; ``grasp.segment``) → normalisation to the reference
hand (§7.3.2; ``grasp.normalize``) → VSG spring constants by the scheme of Ch 6
(``grasp.estimate``), refined on the reproduced motion with the preshape equilibria moved to the
demonstrated preshape (:func:`with_demonstrated_preshape`,
``grasp.estimate.refine_by_reproduction``) → DMP of the hand approach: position by RFWR (or
LWR), orientation as a quaternion DMP (§6.5; ``grasp.dmp``).

The result, :class:`LearnedPrimitive`, is plain JSON via :meth:`LearnedPrimitive.to_dict`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from grasp import objects, synth, taxonomy
from grasp.demo import Demonstration, DemonstrationError, fill_gaps
from grasp.dmp import DMP, QuaternionDMP, basis_features
from grasp.estimate import (EstimationConfig, EstimationResult, Observations,
                            build_observations, estimate_parameters, fingertip_derivatives,
                            refine_by_reproduction, reproduce, with_preshape_points)
from grasp.handframe import fingertips_in_hand_frame, hand_frames, rotation_to_quaternion
from grasp.normalize import estimate_hand_length, hand_length_ratio, to_reference_hand
from grasp.rfwr import RFWR
from grasp.segment import Segmentation, segment, smooth, smooth_tracks
from grasp.vsg import VSGParameters

N_DMP_BASIS = 15
"""Basis functions of the hand approach DMP (§8.3: 10–20 are needed)."""
LIMIT_MARGIN = 0.1
"""The demonstrated fingertip distances from the palm lie at least this fraction inside the
stabilisation limits of Eq 4.21 (the demonstrating hand reached them, so they are reachable)."""

SUBSET_SIZE_MOCAP_S = 0.2
SUBSET_SIZE_STEREO_S = 0.6
"""Subset durations (s). Mocap: the thesis's 20–25 frames at 100 Hz. Stereo: the thesis chose
the size "to maximize the number of feasible local solutions ... experimentally" (§8.3.1,
8–10 frames at 20 Hz); on our 25 Hz, 4 mm data 8, 10 and 15 frames gave 30 %, 16 % and 64 %
feasible subset solutions over eight demonstrations, so 15 frames (0.6 s)."""


IN_HAND_WINDOW_STEREO_S = 0.5
"""At stereo rates (20–25 Hz) the in-hand fingertips are smoothed once more (Savitzky–Golay,
s) after the hand frame: Eq 5.24 builds the frame from three noisy fingertips, whose noise its
rotation carries to every in-hand fingertip. Measured on the twelve Table 8.2 types (25 Hz,
4 mm noise, two seeds) against the same demonstrations sampled without noise and not
smoothed: the involved in-hand fingertips lie 7.2–7.5 mm from them without this step and
6.6 / 4.8–5.6 / 5.8 mm with windows of 0.3 / 0.5 / 0.7 s. (Smoothing the base-frame tracks
more instead moves Tend by up to 5 frames.) Mocap rates need no second pass (the frame comes
from markers)."""


DEMO_CONVERGENCE = {"epsilon": 1e-3, "max_sweeps": 5, "max_outer": 2, "lm_tolerance": 1e-5}
"""Convergence settings for measured demonstrations: their model error (§8.3.1) is far above
what a tighter Eq 6.10 threshold would resolve (the 1e-4 default serves simulated data)."""


def estimation_config_for(dt: float, **overrides) -> EstimationConfig:
    """The estimation meta parameters for a sampling interval (mocap ≤ 20 ms, else stereo)."""
    size_s = SUBSET_SIZE_MOCAP_S if dt <= 0.02 else SUBSET_SIZE_STEREO_S
    settings = {"subset_size": max(8, int(round(size_s / dt))), **DEMO_CONVERGENCE, **overrides}
    return EstimationConfig(**settings)


@dataclass
class LearnedPrimitive:
    """What one demonstration teaches: VSG instance, hand approach DMPs, segmentation, diagnostics."""

    vsg: VSGParameters
    hand_dmp: DMP
    orientation_dmp: QuaternionDMP
    segmentation: Segmentation
    hand_length_m: float
    diagnostics: dict = field(default_factory=dict)
    fingertips_reference: np.ndarray | None = None
    """(T, 5, 3) the segmented, normalised in-hand fingertips the VSG was fitted to (m)."""

    def to_dict(self) -> dict:
        def dmp_dict(d):
            return {"weights": d.weights.tolist(), "centres": d.centres.tolist(),
                    "widths": d.widths.tolist(), "start": d.start.tolist(),
                    "goal": d.goal.tolist(), "duration": d.duration, "alpha": d.alpha,
                    "stiffness": d.stiffness, "damping": d.damping}
        return {"vsg": self.vsg.to_dict(), "hand_dmp": dmp_dict(self.hand_dmp),
                "orientation_dmp": dmp_dict(self.orientation_dmp),
                "segmentation": self.segmentation.to_dict(),
                "hand_length_m": self.hand_length_m,
                "hand_length_ratio": hand_length_ratio(self.hand_length_m),
                "diagnostics": self.diagnostics}


def fingers_for(grasp_type: str | None) -> np.ndarray:
    """Fingers involved: from the taxonomy when the grasp type is known, else all five."""
    if grasp_type is None:
        return np.ones(5, dtype=bool)
    return np.array(taxonomy.grasp_type(grasp_type).fingers_involved, dtype=bool)


def vsg_geometry(G: np.ndarray, seg_pre: int, fingers: np.ndarray, t_pre: float, t_end: float,
                 grasp_type: str | None = None) -> VSGParameters:
    """The VSG instance (stiffness still unknown) that a segmented, normalised in-hand
    trajectory G (frames Tstart..Tend) defines: contacts and spring lengths from the final
    configuration (Eq 4.18, §4.3.1), preshape contact lengths from the fingertip distances to
    their contacts at Tpre (the preshape equilibrium, §4.3.5), stabilisation limits of the
    reference hand widened to contain the demonstration. The Ch 6 scheme estimates the
    constants on it; :func:`with_demonstrated_preshape` moves its preshape equilibria for
    the refinement."""
    final = G[-1]
    pre_len = np.where(fingers, np.linalg.norm(G[seg_pre] - final, axis=1), 0.0)
    d = np.linalg.norm(G, axis=2)
    lo = np.minimum(taxonomy.REFERENCE_STABILISATION_MIN, (1.0 - LIMIT_MARGIN) * d.min(axis=0))
    hi = np.maximum(taxonomy.REFERENCE_STABILISATION_MAX, (1.0 + LIMIT_MARGIN) * d.max(axis=0))
    volar = bool(taxonomy.grasp_type(grasp_type).volar) if grasp_type else False
    return VSGParameters.from_final_configuration(
        np.ones(11), final, fingers, stabilisation_min=lo, stabilisation_max=hi,
        preshape_lengths=pre_len, t_pre=t_pre, t_end=t_end, volar=volar, grasp_type=grasp_type)


def with_demonstrated_preshape(geometry: VSGParameters, preshape: np.ndarray) -> VSGParameters:
    """``geometry`` with its preshape points (§4.3.5, ``contact + l_i n_i``) at the
    demonstrated fingertips at Tpre, ``preshape`` (5, 3): per involved finger, l_i the distance
    from its contact and n_i the direction to it (``VSGParameters.preshape_directions``).

    §4.3.5 creates the preshape equilibrium "by adapting the spring lengths of the
    representation to the underlying grasp example"; its l = r_max - r along the object's
    radius assumes the hand opens radially about one point. A human hand does not: in the
    volar wraps some fingers stay nearly still in preshape while others open sideways, and the
    best single centre (least squares over a centre within 10 cm of the grip centre) left the
    preshape points 14–48 mm from the fingertips at Tpre and the four wraps' reproduction
    10–22 mm off (``python -m bench.estimation``, mocap- and stereo-like, seed 0); with the
    demonstrated points 4–9 mm.

    Not used by the Ch 6 scheme: it estimates on :func:`vsg_geometry`'s instance (the thesis's
    grip-centre preshape, on which its subset solutions agree more, feasible fraction 0.925
    instead of 0.80 mocap-like with a fitted centre); the refinement
    (``grasp.estimate.refine_by_reproduction``) starts from these points and fits them, within
    ``grasp.estimate.REFINEMENT_PRESHAPE_OFFSET_M``, with the constants."""
    return with_preshape_points(geometry, preshape)


def fit_forcing_rfwr(dmp: DMP, times: np.ndarray, x: np.ndarray, v: np.ndarray, a: np.ndarray,
                     seed: int = 0) -> dict:
    """Fit the position DMP's forcing term by RFWR (§6.5; Schaal & Atkeson 1998).

    The forcing targets follow Eq 6.53 (f = tau^2 x'' - K (g - x) + D tau x'). RFWR learns
    f(s) incrementally with its own receptive fields; the DMP's fixed basis (Eq 4.29) then
    takes the weights that best reproduce the RFWR model on a dense phase grid (linear
    least squares). Returns fit diagnostics (fields, RMS target and transfer errors).
    """
    t = times - times[0]
    tau = float(t[-1])
    dmp.duration = tau
    dmp.set_start(x[0])
    dmp.set_goal(x[-1])
    s = dmp.canonical.phase(t, tau)
    targets = tau * tau * a - dmp.stiffness * (dmp.goal - x) + dmp.damping * tau * v
    scale = max(float(np.abs(targets).max()), 1e-9)
    model = RFWR(1, x.shape[1]).fit(s[:, None], targets / scale, rng=np.random.default_rng(seed))
    grid = dmp.canonical.phase(np.linspace(0.0, tau, 400), tau)
    f_grid = model.predict(grid[:, None]) * scale
    Phi = basis_features(grid, dmp.centres, dmp.widths)
    W, *_ = np.linalg.lstsq(Phi, f_grid, rcond=None)
    dmp.weights = W.T.copy()
    fitted = basis_features(s, dmp.centres, dmp.widths) @ dmp.weights.T
    rfwr_pred = model.predict(s[:, None]) * scale
    return {"rfwr_fields": model.n_fields,
            "rfwr_rms": float(np.sqrt(np.mean((rfwr_pred - targets) ** 2))),
            "dmp_rms": float(np.sqrt(np.mean((fitted - targets) ** 2))),
            "target_rms": float(np.sqrt(np.mean(targets ** 2)))}


RELAXED_WINDOW_S = 0.3
"""The hand length is estimated from the frames this long before Tstart (the relaxed hand held
still before the reach; earlier frames may show the open hand of the tracker's start)."""
END_OBSERVATION_WINDOW_S = 0.2
"""A fingertip counts as seen in the final configuration when tracked this close to Tend (s): at
stereo rates, a few frames either side of the closed grasp."""


def warm_up(seed: int = 0) -> float:
    """Learn one synthetic stereo-like tripod demonstration (``grasp.synth``) and return the
    wall time it took (s).

    The estimator and the grasp integrator run compiled (numba, ``cache=True``): the first
    learning in a process compiles them, 40–90 s on a fresh install, or loads them from
    numba's on-disk cache, about a second. A service calls this at start, in the background,
    so the first real demonstration does not wait for the compiler.
    """
    t0 = time.perf_counter()
    obj = objects.get_object("cylinder_medium")
    pose = objects.pose_matrix(np.array([0.55, 0.0, 0.75 + obj.rest_height]), np.array([1.0, 0.0, 0.0, 0.0]))
    start = pose @ obj.grasps["tripod"].hand_pose
    start[:3, 3] += [-0.25, -0.2, 0.1]
    motion = synth.generate_demonstration("tripod", obj, pose, start, seed=seed, rate_hz=100.0)
    sample = synth.sample_stereo(motion, 25.0, 0.004, seed=seed)
    learn_primitive(Demonstration(t=sample.t, hand_position=sample.hand_position, fingertips=sample.fingertips,
                                  source="stereo", hand_length_m=motion.hand_length,
                                  object_position=pose[:3, 3]), grasp_type="tripod", seed=seed)
    return time.perf_counter() - t0


def demonstrated_hand_length(demo: Demonstration, object_position: np.ndarray | None = None) -> float:
    """The demonstrator's hand length (m) estimated from the demonstration itself (§7.3.2,
    ``grasp.normalize.estimate_hand_length``): the palm-to-fingertip distances of the frames in
    the :data:`RELAXED_WINDOW_S` before Tstart (Eq 5.25/5.26 segmentation of the smoothed,
    gap-filled tracks). For demonstrators whose hand was not measured (markerless observation).

    Raises:
        DemonstrationError: no grasping movement found, or an implausible estimate.
    """
    demo.validate()
    smoothed = smooth_tracks(fill_gaps(demo))
    obj = demo.object_position if object_position is None else np.asarray(object_position, float)
    try:
        seg = segment(smoothed.t, smoothed.fingertips, smoothed.hand_position,
                      obj if demo.source != "mocap" else None, fingers_for(demo.label))
    except ValueError as exc:
        raise DemonstrationError(str(exc)) from None
    rest = (smoothed.t >= seg.t_start - RELAXED_WINDOW_S) & (smoothed.t <= seg.t_start)
    return estimate_hand_length(smoothed.fingertips[rest] - smoothed.hand_position[rest][:, None])


@dataclass
class PreparedDemonstration:
    """A demonstration cut, framed and normalised, with its observation matrices (Ch 6)."""

    demo: Demonstration
    smoothed: Demonstration
    frames: np.ndarray
    """(T, 3, 3) hand frames of every frame."""
    segmentation: Segmentation
    fingertips: np.ndarray
    """(n, 5, 3) normalised in-hand fingertips from Tstart to Tend (m)."""
    t_vsg: np.ndarray
    geometry: VSGParameters
    observations: Observations
    tend_rule: str
    observed_at_end: np.ndarray
    """(5,) bool: fingertips tracked, not gap-filled, within :data:`END_OBSERVATION_WINDOW_S` of
    Tend (their final configuration was seen rather than carried along with the hand)."""
    closing_tracked: np.ndarray
    """(5,) fraction of the frames from Tpre to Tend in which each fingertip was tracked (the
    closing the estimation learns from; the rest of it is gap filling)."""


def observed_at(demo: Demonstration, t: float, window_s: float = END_OBSERVATION_WINDOW_S) -> np.ndarray:
    """(5,) bool: the fingertips of ``demo`` with a tracked (not gap) sample within ``window_s``
    seconds of time ``t`` (s)."""
    near = np.abs(np.asarray(demo.t) - t) <= window_s
    tracked = np.isfinite(demo.fingertips).all(axis=2)
    return (tracked & near[:, None]).any(axis=0)


def tracked_fraction(demo: Demonstration, t0: float, t1: float) -> np.ndarray:
    """(5,) fraction of the frames of ``demo`` with time in [t0, t1] (s) in which each fingertip
    was tracked (not a gap); zeros when no frame lies there."""
    within = (np.asarray(demo.t) >= t0) & (np.asarray(demo.t) <= t1)
    if not within.any():
        return np.zeros(5)
    return np.isfinite(demo.fingertips[within]).all(axis=2).mean(axis=0)


def prepare_demonstration(demo: Demonstration, object_position: np.ndarray | None = None, *,
                          grasp_type: str | None = None,
                          fingers_involved: np.ndarray | None = None) -> PreparedDemonstration:
    """Validation, gap filling, smoothing, hand frame (Eq 5.23/5.24), segmentation
    (Eq 5.25–5.27), normalisation (§7.3.2) and observation matrices (Eq 6.2–6.6).

    Raises:
        DemonstrationError: the demonstration cannot give a primitive (the message says why).
    """
    demo.validate()
    grasp_type = grasp_type if grasp_type is not None else demo.label
    fingers = fingers_for(grasp_type) if fingers_involved is None else \
        np.asarray(fingers_involved, dtype=bool)
    obj = demo.object_position if object_position is None else np.asarray(object_position, float)
    smoothed = smooth_tracks(fill_gaps(demo))
    R = hand_frames(smoothed)
    G = fingertips_in_hand_frame(smoothed.fingertips, smoothed.hand_position, R)
    markerless = demo.source != "mocap"
    try:
        seg = segment(smoothed.t, smoothed.fingertips, smoothed.hand_position,
                      obj if markerless else None, fingers)
    except ValueError as exc:
        raise DemonstrationError(str(exc)) from None
    if seg.end - seg.start < 10:
        raise DemonstrationError(
            f"grasp segment has only {seg.end - seg.start + 1} frames (Tstart {seg.t_start:.3f} s, "
            f"Tend {seg.t_end:.3f} s): no grasping movement found")
    frames = slice(seg.start, seg.end + 1)
    t_vsg = smoothed.t[frames] - seg.t_start
    G_ref = to_reference_hand(G, demo.hand_length_m)
    if demo.dt > 0.02:
        G_ref = smooth(G_ref, demo.dt, window_s=IN_HAND_WINDOW_STEREO_S)
    Gn = G_ref[frames]
    t_pre, t_end = seg.t_pre - seg.t_start, seg.t_end - seg.t_start
    geometry = vsg_geometry(Gn, seg.pre - seg.start, fingers, t_pre, t_end, grasp_type)
    # Human movement is smooth through Tpre (unlike the VSG, whose contact ramp restarts
    # there), and differentiating the whole recording keeps filter edges away from Tstart/Tend.
    _, v, a, kappa = fingertip_derivatives(smoothed.t, G_ref)
    obs = build_observations(t_vsg, Gn, v[frames], a[frames], geometry, kappa=kappa)
    return PreparedDemonstration(
        demo=demo, smoothed=smoothed, frames=R, segmentation=seg, fingertips=Gn, t_vsg=t_vsg,
        geometry=geometry, observations=obs,
        tend_rule="Eq 5.26" if markerless and obj is not None else "Eq 5.25",
        observed_at_end=observed_at(demo, seg.t_end),
        closing_tracked=tracked_fraction(demo, seg.t_pre, seg.t_end))


def learn_primitive(demo: Demonstration, object_position: np.ndarray | None = None, *,
                    grasp_type: str | None = None, fingers_involved: np.ndarray | None = None,
                    dmp_method: Literal["rfwr", "lwr"] = "rfwr",
                    estimation: EstimationConfig | None = None,
                    seed: int = 0) -> LearnedPrimitive:
    """Learn a grasp primitive from one demonstration: :func:`prepare_demonstration`, then
    :func:`learn_prepared`.

    Args:
        demo: the demonstration (validated here; gaps are filled).
        object_position: (3,) grasped object position (base frame, m); used by the markerless
            Tend (Eq 5.26). Defaults to ``demo.object_position``.
        grasp_type: the label given with the demonstration (canonical id), if any; it decides
            the fingers involved and volar. Defaults to ``demo.label``.
        fingers_involved: (5,) bool override of the fingers taking part in the grasp.
        dmp_method: "rfwr" (§6.5, the thesis's choice) or "lwr" for the position DMP.
        estimation: meta parameters of the Ch 6 scheme (default: by sampling rate).

    Raises:
        DemonstrationError: the demonstration cannot give a primitive (the message says why).
    """
    prep = prepare_demonstration(demo, object_position, grasp_type=grasp_type,
                                 fingers_involved=fingers_involved)
    return learn_prepared(prep, dmp_method=dmp_method, estimation=estimation, seed=seed)


def learn_prepared(prep: PreparedDemonstration, *, dmp_method: Literal["rfwr", "lwr"] = "rfwr",
                   estimation: EstimationConfig | None = None, seed: int = 0) -> LearnedPrimitive:
    """The primitive of a prepared demonstration: VSG estimation (Ch 6) and its refinement by
    reproduction on ``prep.geometry``, the hand-approach DMP (RFWR or LWR, §6.5) and the
    orientation DMP, over the segment Tstart..Tend."""
    t0 = time.perf_counter()
    if dmp_method not in ("rfwr", "lwr"):
        raise ValueError(f"dmp_method must be 'rfwr' or 'lwr', got {dmp_method!r}")
    demo = prep.demo
    cfg = estimation or estimation_config_for(demo.dt, seed=seed)
    result: EstimationResult = estimate_parameters(prep.observations, cfg)
    seg = prep.segmentation
    geometry = with_demonstrated_preshape(prep.geometry, prep.fingertips[seg.pre - seg.start])
    refined = refine_by_reproduction(geometry, prep.fingertips, prep.t_vsg, result.k)
    vsg = refined.vsg

    frames = slice(seg.start, seg.end + 1)
    hand = prep.smoothed.hand_position[frames]
    hand_dmp = DMP(3, N_DMP_BASIS)
    if dmp_method == "rfwr":
        dt = demo.dt
        hv, ha = smooth(hand, dt, deriv=1), smooth(hand, dt, deriv=2)
        dmp_diag = fit_forcing_rfwr(hand_dmp, prep.t_vsg, hand, hv, ha, seed=seed)
    else:
        hand_dmp.fit(prep.t_vsg, hand)
        dmp_diag = {}
    orientation_dmp = QuaternionDMP(N_DMP_BASIS).fit(
        prep.t_vsg, rotation_to_quaternion(prep.frames[frames]))

    diagnostics = {"estimation": result.diagnostics(), "refinement": refined.diagnostics(),
                   "dmp": {"method": dmp_method, **dmp_diag},
                   "hand_frame": "markers (Eq 5.23)" if "RPM" in demo.markers else
                   "fingertips (Eq 5.24)",
                   "tend_rule": prep.tend_rule,
                   "filled_gaps": bool(demo.has_gaps()),
                   "learn_time_s": time.perf_counter() - t0}
    return LearnedPrimitive(vsg=vsg, hand_dmp=hand_dmp, orientation_dmp=orientation_dmp,
                            segmentation=seg, hand_length_m=demo.hand_length_m,
                            diagnostics=diagnostics, fingertips_reference=prep.fingertips)


def reproduce_fingertips(primitive: LearnedPrimitive) -> np.ndarray:
    """The learned VSG's fingertip movement under the demonstrated conditions
    (``grasp.estimate.reproduce``: from the demonstrated start configuration at rest, over the
    demonstrated Tend, with the demonstrated contacts), sampled at the demonstration's frames;
    (T, 5, 3) in the reference hand's frame (m)."""
    G = primitive.fingertips_reference
    if G is None:
        raise ValueError("primitive carries no demonstration trajectory")
    seg = primitive.segmentation
    return reproduce(primitive.vsg, G[0], np.linspace(0.0, seg.t_end - seg.t_start, len(G)))


def reproduction_error_m(primitive: LearnedPrimitive) -> float:
    """Mean fingertip deviation (m, subject hand scale) between demonstration and reproduction
    over the involved fingers and all frames (§8.3.1)."""
    G = primitive.fingertips_reference
    rep = reproduce_fingertips(primitive)
    fingers = primitive.vsg.fingers_involved
    dev = np.linalg.norm(rep - G, axis=2)[:, fingers]
    return float(dev.mean() * hand_length_ratio(primitive.hand_length_m))
