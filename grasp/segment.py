"""Segmentation of a grasp demonstration into preshape and enclose (thesis §5.4.1).

``G(i)`` is the trajectory of fingertip ``i`` in the hand frame (0 = thumb).

* Tend, marker-based (Eq 5.25): the frame where the fingertip speed
  ``sqrt(sum_i |dG(i)/dt|^2)`` is minimal once the fingers have closed.
* Tend, markerless (Eq 5.26): the same speed plus the mean distance ``1/N sum_i |x_g - G(i)|``
  of the fingertips (base frame) to the object position ``x_g``, which keeps a hand that
  stops near, but not at, the object from ending the grasp.
* Tpre (Eq 5.27): the frame of maximal grip aperture, the distance between the thumb and the
  virtual finger (mean of the other fingertips), between the start and Tend; for a hand that
  never opens (the aperture only falls) the onset of the closing.
* Tstart: the onset of motion, where hand-plus-fingertip speed first exceeds
  :data:`ONSET_FRACTION` of its peak.

Noise: positions are differentiated with a Savitzky–Golay filter (cubic, window
:func:`savgol_window` ≈ 0.15 s, at least 5 frames). We chose it over a Butterworth low-pass
because it differentiates and smooths in one step, has no phase lag at the end points that
decide Tend, and keeps the shape of minimum-jerk speed peaks at both 100 Hz (15 frames)
and 20–25 Hz (5 frames).

Eq 5.25/5.26 are argmins over a plateau once the hand is at rest, so the raw argmin would pick
a noise minimum anywhere in the hold phase. We search between the reach's speed peak and the
next movement (a demonstration may go on: lift, place, release) and take the *first* frame
whose cost is within :data:`END_TOLERANCE` of the peak-to-rest range above the rest level (the
minimum of the running median of the cost, which ignores single noise dips): the earliest
frame at which the cost reaches its minimal level.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np
from scipy.ndimage import median_filter
from scipy.signal import savgol_filter

from grasp.demo import Demonstration

ONSET_FRACTION = 0.05
"""Tstart: fraction of the peak speed that marks the onset of motion."""
END_TOLERANCE = 0.03
"""Tend at stereo rates: a frame is at rest when its cost is below rest + tol * (peak - rest)."""
END_TOLERANCE_MOCAP = 0.01
"""Tend at mocap rates (≥ 50 Hz, sub-millimetre noise): the slow final approach of precision
grasps stays above the noise floor longer, so a lower threshold finds its end."""
"""Tend: a frame is at the minimal level when its cost is below min + tol * (peak - min)."""
CLOSING_ONSET_FRACTION = 0.1
"""Tpre without an aperture maximum: fraction of the peak closing speed that marks the onset
of the enclose (:func:`closing_onset_index`)."""
SAVGOL_WINDOW_S = 0.15
SAVGOL_POLYORDER = 3


def savgol_window(dt: float, window_s: float = SAVGOL_WINDOW_S, n_frames: int | None = None) -> int:
    """Odd Savitzky–Golay window length (frames) covering about ``window_s`` seconds."""
    w = max(5, int(round(window_s / dt)) | 1)
    if n_frames is not None:
        w = min(w, n_frames if n_frames % 2 else n_frames - 1)
    return w


def smooth(x: np.ndarray, dt: float, deriv: int = 0, window_s: float = SAVGOL_WINDOW_S) -> np.ndarray:
    """Savitzky–Golay smoothed signal (``deriv=0``) or its derivative along axis 0 (units/s^deriv)."""
    w = savgol_window(dt, window_s, x.shape[0])
    return savgol_filter(x, w, min(SAVGOL_POLYORDER, w - 1), deriv=deriv, delta=dt, axis=0,
                         mode="interp")


def smoothing_window_s(dt: float) -> float:
    """Savitzky–Golay window (s) for a sampling interval: 0.15 s for mocap rates (≥ 50 Hz),
    0.3 s for stereo rates (20–25 Hz), whose noise is several millimetres."""
    return SAVGOL_WINDOW_S if dt <= 0.02 else 2.0 * SAVGOL_WINDOW_S


def smooth_tracks(demo: Demonstration) -> Demonstration:
    """Savitzky–Golay smoothing of every position track of a gap-free demonstration, done
    before the hand frame is built (Eq 5.24 builds it from fingertips, whose noise would
    otherwise be amplified by the frame's rotation)."""
    if demo.has_gaps():
        raise ValueError("fill the gaps before smoothing (grasp.demo.fill_gaps)")
    w = smoothing_window_s(demo.dt)
    return replace(
        demo, hand_position=smooth(demo.hand_position, demo.dt, window_s=w),
        fingertips=smooth(demo.fingertips, demo.dt, window_s=w),
        markers={k: smooth(v, demo.dt, window_s=w) for k, v in demo.markers.items()})


def fingertip_speed(G: np.ndarray, dt: float) -> np.ndarray:
    """``sqrt(sum_i |dG(i)/dt|^2)`` per frame (m/s) of (T, N, 3) in-hand fingertips (Eq 5.25)."""
    v = smooth(G.reshape(len(G), -1), dt, deriv=1)
    speed = np.sqrt(np.sum(v ** 2, axis=1))
    return _hold_edges(speed, savgol_window(dt, n_frames=len(G)) // 2)


def _hold_edges(x: np.ndarray, half: int) -> np.ndarray:
    """Replace the first and last ``half`` samples, where a Savitzky–Golay derivative
    extrapolates a polynomial and noise makes it jump, by the nearest interior value."""
    if len(x) > 2 * half + 1 and half > 0:
        x = x.copy()
        x[:half] = x[half]
        x[-half:] = x[-half - 1]
    return x


def grip_aperture(G: np.ndarray) -> np.ndarray:
    """Eq 5.27 aperture: ``|G(0) - 1/(N-1) sum_{i>=1} G(i)|`` per frame (m)."""
    return np.linalg.norm(G[:, 0] - G[:, 1:].mean(axis=1), axis=1)


@dataclass(frozen=True)
class Segmentation:
    """Frame indices (into the demonstration) and times (s) of the grasp phases."""

    start: int
    pre: int
    end: int
    t_start: float
    t_pre: float
    t_end: float

    def to_dict(self) -> dict:
        return asdict(self)


def first_movement(speed: np.ndarray, fraction: float = 0.5, rest_fraction: float = 0.1
                   ) -> tuple[int, int]:
    """(peak, stop) of the first movement: its speed peak, and the frame where the speed, after
    falling below ``rest_fraction`` of the global maximum (the hand came to rest), next rises
    above ``fraction`` of it (the next movement: lift, place, release, return) or the end."""
    top = float(speed.max())
    first = int(np.argmax(speed >= fraction * top))
    rest = np.flatnonzero(speed[first:] < rest_fraction * top)
    settle = first + int(rest[0]) if rest.size else len(speed)
    peak = first + int(np.argmax(speed[first:settle]))
    rise = np.flatnonzero(speed[settle:] >= fraction * top)
    stop = settle + int(rise[0]) if rise.size else len(speed)
    return peak, stop


def t_end_index(fingertips: np.ndarray, dt: float, object_position: np.ndarray | None = None
                ) -> int:
    """Tend by Eq 5.25, or by Eq 5.26 when the object position is given; ``fingertips``
    (T, 5, 3) in the base frame, so the speed vanishes only when hand and fingers are both at
    rest. Searched between the reach's speed peak and the next movement."""
    speed = fingertip_speed(fingertips, dt)
    cost = speed
    if object_position is not None:
        dist = np.linalg.norm(fingertips - object_position[None, None, :], axis=2).mean(axis=1)
        cost = speed + dist
    peak, stop = first_movement(speed)
    window = cost[peak:stop]
    rest = median_filter(window, size=savgol_window(dt), mode="nearest")
    lo, hi = float(rest.min()), float(window[0])
    tol = END_TOLERANCE_MOCAP if dt <= 0.02 else END_TOLERANCE
    return peak + int(np.argmax(window <= lo + tol * (hi - lo)))


def t_pre_index(G: np.ndarray, start: int, end: int, dt: float) -> int:
    """Tpre by Eq 5.27: the frame of maximal grip aperture in ``(start, end)``.

    The aperture is flat at its maximum, so under noise its raw argmax wanders; we take the
    maximum of a least-squares cubic (a parabola would be biased by the different speeds of
    opening and closing) fitted to the smoothed aperture over one smoothing window around the
    argmax.

    A grasp whose relaxed hand is already wider than the object (a disk taken from above by
    the spread hand) never opens: its aperture only falls, so the argmax lies at Tstart and
    Eq 5.27 would leave no preshape. Eq 5.27 marks Tpre as the end of the preshape and the
    beginning of the enclose, the closing of the two virtual fingers onto the object; without
    an aperture maximum we therefore take the onset of that closing
    (:func:`closing_onset_index`), the frame after which the aperture falls fast.
    """
    if end - start < 3:
        raise ValueError("segment too short to find Tpre")
    aperture = smooth(grip_aperture(G), dt)
    k = start + 1 + int(np.argmax(aperture[start + 1:end]))
    half = savgol_window(dt) // 2
    if k <= start + half:
        return closing_onset_index(aperture, start, end, dt)
    lo, hi = max(start + 1, k - half), min(end - 1, k + half)
    if hi - lo >= 4:
        u = np.arange(lo, hi + 1) - k
        coeffs = np.polyfit(u, aperture[lo:hi + 1], 3)
        fine = np.linspace(u[0], u[-1], 20 * len(u))
        k = int(round(k + fine[int(np.argmax(np.polyval(coeffs, fine)))]))
    return int(np.clip(k, start + 1, end - 1))


def closing_onset_index(aperture: np.ndarray, start: int, end: int, dt: float) -> int:
    """Tpre of a grasp without an aperture maximum (see :func:`t_pre_index`): the last frame
    before the fastest closing, within ``(start, end)``, at which the closing speed
    ``-d aperture/dt`` (m/s) is below :data:`CLOSING_ONSET_FRACTION` of that peak — the
    start of the enclose, as Tstart is the start of the motion (:func:`motion_onset_index`)."""
    closing = -smooth(aperture, dt, deriv=1)
    peak = start + 1 + int(np.argmax(closing[start + 1:end]))
    below = np.flatnonzero(closing[start + 1:peak] < CLOSING_ONSET_FRACTION * closing[peak])
    k = start + 1 + int(below[-1]) if below.size else start + 1
    return int(np.clip(k, start + 1, end - 1))


def motion_onset_index(hand_position: np.ndarray, fingertips: np.ndarray, dt: float) -> int:
    """Tstart: the last frame before the first movement's peak of hand plus fingertip speed
    (m/s) at which the speed is below ONSET_FRACTION of its range above the noise floor
    (10th percentile)."""
    v_hand = _hold_edges(np.linalg.norm(smooth(hand_position, dt, deriv=1), axis=1),
                         savgol_window(dt, n_frames=len(hand_position)) // 2)
    speed = v_hand + fingertip_speed(fingertips, dt)
    floor = float(np.percentile(speed, 10))
    peak, _ = first_movement(speed)
    below = np.flatnonzero(speed[:peak] < floor + ONSET_FRACTION * (speed[peak] - floor))
    return int(below[-1]) if below.size else 0


def segment(t: np.ndarray, fingertips: np.ndarray, hand_position: np.ndarray,
            object_position: np.ndarray | None = None,
            fingers: np.ndarray | None = None) -> Segmentation:
    """Cut a demonstration: Tstart (motion onset), Tend (Eq 5.25, or Eq 5.26 with the object
    position), Tpre (Eq 5.27).

    Args:
        t: (T,) time stamps, s.
        fingertips: (T, 5, 3) fingertip positions in the base frame, m (smoothed).
        hand_position: (T, 3) hand positions in the base frame, m.
        object_position: (3,) object position in the base frame (markerless Eq 5.26).
        fingers: (5,) bool fingers involved; the virtual finger of Eq 5.27 is the mean of the
            involved non-thumb fingers (default: all four, as printed).
    """
    dt = float(np.median(np.diff(t)))
    G = fingertips if fingers is None else _virtual_finger_view(fingertips, fingers)
    start = motion_onset_index(hand_position, fingertips, dt)
    end = t_end_index(fingertips, dt, object_position)
    if end - start < 3:
        raise ValueError("no grasping movement found: Tend lies at the motion onset")
    pre = t_pre_index(G, start, end, dt)
    return Segmentation(start=start, pre=pre, end=end, t_start=float(t[start]),
                        t_pre=float(t[pre]), t_end=float(t[end]))


def _virtual_finger_view(fingertips: np.ndarray, fingers: np.ndarray) -> np.ndarray:
    """Thumb plus the involved other fingertips, so that Eq 5.27's mean runs over them."""
    fingers = np.asarray(fingers, dtype=bool)
    others = np.flatnonzero(fingers[1:]) + 1
    if others.size == 0:
        others = np.arange(1, 5)
    return np.concatenate([fingertips[:, :1], fingertips[:, others]], axis=1)
