"""Finding demonstrations in track streams: the hand moves toward an object and stops (DESIGN §5).

:class:`DemonstrationDetector` is fed hand samples (the clock of the stream), fingertip
samples and object positions as they arrive, and answers with :class:`Started`,
:class:`Ended` (carrying the cut-out :class:`grasp.demo.Demonstration`) and
:class:`Failed` (with the reason). It is plain state, no I/O, so the online service and
the batch import of long mocap recordings use the same logic.

* **Start**: the hand speed over :attr:`DetectorConfig.speed_window_s` exceeds
  ``start_speed`` for ``start_hold_s``; when objects are known, the hand must also move
  *toward* the nearest one (a lift, a transport with the object or a withdrawal does not
  start a demonstration), and after a grasp the hand must first leave the object
  (farther than ``reach_m``): holding, lifting and placing it start nothing. The window
  begins ``preroll_s`` before the start (never before the previous window's end).
* **End**: the hand and the fingers (relative to the hand) have been at rest for
  ``rest_hold_s``, or the hand, having slowed below ``settle_speed`` at the object (thesis
  A.4: observation stops once the hand reaches the object), moves on faster than
  ``start_speed`` (the lift that follows a grasp). With objects known, the window is a
  grasp if the hand stopped within ``reach_m`` of the nearest object. Without objects
  (mocap without an object marker) only the grip tells a grasp from a lift or a return:
  the aperture must reach its maximum after the hand's peak speed and then close by
  ``min_closure_m`` (the preshape–enclose pattern of Eq 5.27; a release-and-withdraw has its
  maximum aperture before the speed peak).
* **Failure** (each a :class:`Failed` with a reason, the detector then waits for the next
  start): the hand track lost longer than ``max_gap_s``; no end within ``max_duration_s``;
  the hand withdrawing from the object before grasping it (an aborted demonstration: its
  distance to the object, the median over the speed window, grows by ``withdraw_m``); a
  stop away from any object; fingers that never closed; a fingertip tracked in fewer than two
  frames; every fingertip lost while the hand still had more than ``max_unseen_approach_m`` to
  go (the tracker never saw the grasp); data the demonstration type refuses. Samples with a
  time stamp not after the previous one are dropped and counted, except a jump back by more
  than ``reset_jump_s``: that is a simulator reset (the clock restarts), so the detector
  starts afresh (a running demonstration fails with code ``reset``).
* **Fingertips a markerless tracker lost**: the fingers need not be tracked all in one frame.
  Per fingertip the window keeps the longest stretch of its track whose gaps gap filling can
  bridge (:data:`grasp.demo.MAX_GAP_S`); samples beyond a longer gap (a finger hidden by the
  object for most of the closing, glimpsed again) are dropped, as are samples farther from the
  hand than any fingertip can be (:data:`grasp.demo.MAX_FINGERTIP_TO_HAND_M`). Hand samples a
  tracker's glitch threw away from the track (:func:`grasp.demo.implausible_jumps`) are gaps.

Detection works on generous windows; the precise cut (Tstart, Tpre, Tend) is
:func:`grasp.segment.segment`'s job (Eq 5.25–5.27).
"""

from __future__ import annotations

import itertools
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from grasp.demo import (FINGER_NAMES, MAX_FINGERTIP_TO_HAND_M, MAX_GAP_S, Demonstration, DemonstrationError, Source,
                        implausible_jumps)
from grasp.segment import grip_aperture


@dataclass(frozen=True)
class DetectorConfig:
    speed_window_s: float = 0.3
    start_speed: float = 0.12
    """m/s: hand speed that starts a demonstration (4 mm stereo noise gives ≈ 0.03 m/s over 0.3 s)."""
    start_hold_s: float = 0.1
    approach_fraction: float = 0.5
    """With objects known: the speed toward the nearest object must be this fraction of the speed."""
    rest_speed: float = 0.05
    """m/s: hand speed and mean fingertip speed (relative to the hand) counted as rest."""
    settle_speed: float = 0.08
    """m/s: the hand slowing below this at the object has arrived; moving faster than
    ``start_speed`` again (a lift, a release) then ends the demonstration."""
    rest_hold_s: float = 0.3
    preroll_s: float = 1.0
    """Rest kept before the detected start (the segmentation smooths; its edges need margin)."""
    max_duration_s: float = 12.0
    max_gap_s: float = 0.6
    reach_m: float = 0.2
    """With objects known: farthest hand–object distance at the end that still counts as a grasp."""
    withdraw_m: float = 0.12
    """With objects known: moving this far away from the closest approach aborts the demonstration."""
    max_unseen_approach_m: float = 0.20
    """The hand may come at most this far to rest after the last fingertip was tracked; farther,
    the fingertips were lost on the reach before the preshape (the maximum grip aperture comes
    about a third of a 0.4–0.6 m reach before its end) and nothing of the grasp was seen. Less
    far, the demonstration is learned and the distance is recorded with its gaps
    (``unseen_approach_m``): the closing was not seen."""
    min_closure_m: float = 0.005
    """Grip aperture must close by at least this much after its maximum."""
    history_s: float = 2.5
    reset_jump_s: float = 1.0
    """A hand stamp this far before the previous one is a clock restart (simulator reset)."""


@dataclass(frozen=True)
class Started:
    demonstration_id: str
    stamp_ns: int


@dataclass(frozen=True)
class Ended:
    demonstration_id: str
    stamp_ns: int
    demonstration: Demonstration
    t0_ns: int
    """Simulation time of the demonstration's first frame (its ``t`` is relative to it)."""
    object_label: str = ""
    gaps: dict = field(default_factory=dict)
    """Frames missing per track (``hand``, ``fingertips``) before gap filling, and
    ``unseen_approach_m``: how far the hand still went after the last fingertip was tracked."""


@dataclass(frozen=True)
class Failed:
    demonstration_id: str
    stamp_ns: int
    reason: str
    code: str
    """Machine-readable: lost, timeout, withdrew, far_from_object, no_closure, bad_data."""


Event = Started | Ended | Failed


@dataclass
class _Sample:
    stamp_ns: int
    hand: np.ndarray  # (3,), NaN when lost


def bridgeable_stretch(t: np.ndarray, valid: np.ndarray, max_gap_s: float) -> np.ndarray:
    """The valid frames (mask) of the longest stretch of a track whose gaps between valid frames are
    at most ``max_gap_s`` (the stretch with the most valid frames; of equal ones the later, nearer
    the grasp); an empty mask without valid frames."""
    idx = np.flatnonzero(valid)
    keep = np.zeros(len(valid), bool)
    if not len(idx):
        return keep
    breaks = np.flatnonzero(np.diff(t[idx]) > max_gap_s)
    runs = np.split(idx, breaks + 1)
    best = max(range(len(runs)), key=lambda k: (len(runs[k]), k))
    keep[runs[best]] = True
    return keep


class DemonstrationDetector:
    """The start/end state machine over one robot's hand, fingertip and object tracks."""

    def __init__(self, config: DetectorConfig | None = None, source: Source = "stereo",
                 hand_length_m: float = 0.19, id_prefix: str = "demo"):
        self.config = config or DetectorConfig()
        self.source = source
        self.hand_length_m = hand_length_m
        self.out_of_order = 0
        self._ids = (f"{id_prefix}-{n:04d}" for n in itertools.count(1))
        self._history: deque[_Sample] = deque()
        self._fingertips: dict[int, np.ndarray] = {}
        self._objects: tuple[np.ndarray, list[str]] = (np.zeros((0, 3)), [])
        self._active: list[_Sample] | None = None
        self._id = ""
        self._fast_since: int | None = None
        self._rest_since: int | None = None
        self._lost_since: int | None = None
        self._closest_m = np.inf
        self._distances: deque[tuple[int, float]] = deque()
        """(stamp, hand–object distance) over the last speed window: the withdrawal test uses their median."""
        self._settled = False
        self._last_window_end_ns = -1
        self._departure_pending = False
        self._last_ns = -1
        self.resets = 0

    def _restart_clock(self, stamp_ns: int) -> list[Event]:
        """The stream's clock went back to ``stamp_ns`` (simulator reset): forget the old timeline
        (fingertip samples of the new one, which may have arrived first, are kept)."""
        failed = self.abort("the simulation was reset during the demonstration", "reset")
        self.resets += 1
        self._history.clear()
        for key in [k for k in self._fingertips if k > stamp_ns]:
            del self._fingertips[key]
        self._fast_since = self._rest_since = self._lost_since = None
        self._last_window_end_ns = -1
        self._departure_pending = False
        self._last_ns = -1
        return failed

    @property
    def active(self) -> bool:
        return self._active is not None

    @property
    def demonstration_id(self) -> str:
        return self._id

    # ------------------------------------------------------------------ inputs

    def on_objects(self, centers: np.ndarray, labels: list[str]) -> None:
        """The latest perceived objects (``centers`` (N, 3), metres; ``labels`` their ids).

        During a demonstration a labelled object that drops out of the stream keeps its last
        estimate: the demonstrator's hand hides the object it grasps from the cameras, and the
        end of the grasp is judged by the distance to that object.
        """
        centers = np.asarray(centers, float).reshape(-1, 3)
        labels = list(labels) + [""] * (len(centers) - len(labels))
        if self._active is not None:
            kept = [(c, label) for c, label in zip(*self._objects) if label and label not in labels]
            if kept:
                centers = np.vstack([centers, [c for c, _ in kept]])
                labels += [label for _, label in kept]
        self._objects = (centers, labels)

    def on_fingertips(self, stamp_ns: int, positions: np.ndarray, lost: np.ndarray) -> None:
        """Fingertips at ``stamp_ns`` ((5, 3) metres); a lost finger is a gap."""
        tips = np.array(positions, float).reshape(5, 3)
        tips[np.asarray(lost, bool)] = np.nan
        self._fingertips[int(stamp_ns)] = tips
        if len(self._fingertips) > 20_000:
            for key in sorted(self._fingertips)[:10_000]:
                del self._fingertips[key]

    def on_hand(self, stamp_ns: int, position: np.ndarray, lost: bool) -> list[Event]:
        """One hand sample; returns what it decided (possibly nothing)."""
        stamp_ns = int(stamp_ns)
        decided: list[Event] = []
        if stamp_ns < self._last_ns - int(self.config.reset_jump_s * 1e9):
            decided = self._restart_clock(stamp_ns)
        elif stamp_ns <= self._last_ns:
            self.out_of_order += 1
            return []
        self._last_ns = stamp_ns
        hand = np.full(3, np.nan) if lost else np.asarray(position, float).reshape(3)
        sample = _Sample(stamp_ns, hand)
        self._history.append(sample)
        horizon = stamp_ns - int(self.config.history_s * 1e9)
        while self._history and self._history[0].stamp_ns < horizon:
            self._history.popleft()
        if self._active is None:
            return decided + self._idle(sample)
        self._active.append(sample)
        return decided + self._running(sample)

    def abort(self, reason: str, code: str = "bad_data") -> list[Event]:
        """Give up the running demonstration (e.g. the service is stopping)."""
        if self._active is None:
            return []
        return [self._fail(reason, code)]

    # ------------------------------------------------------------------ states

    def _velocity(self, samples: list[_Sample] | deque[_Sample]) -> np.ndarray | None:
        """Hand velocity (m/s): the least-squares slope over the last speed window of valid
        samples (a line fit, so stereo noise of several millimetres averages out)."""
        window = int(self.config.speed_window_s * 1e9)
        last = samples[-1]
        if not np.isfinite(last.hand).all():
            return None
        picked = []
        for s in reversed(samples):
            if last.stamp_ns - s.stamp_ns > window:
                break
            if np.isfinite(s.hand).all():
                picked.append(s)
        if len(picked) < 4 or (last.stamp_ns - picked[-1].stamp_ns) < 0.6 * window:
            return None
        t = np.array([p.stamp_ns for p in picked], float) * 1e-9
        x = np.stack([p.hand for p in picked])
        tc = t - t.mean()
        return (tc @ (x - x.mean(axis=0))) / float(tc @ tc)

    def _nearest_object(self, point: np.ndarray) -> tuple[np.ndarray, str, float] | None:
        centers, labels = self._objects
        if not len(centers) or not np.isfinite(point).all():
            return None
        d = np.linalg.norm(centers - point, axis=1)
        k = int(np.argmin(d))
        return centers[k], labels[k] if k < len(labels) else "", float(d[k])

    def _idle(self, sample: _Sample) -> list[Event]:
        cfg = self.config
        if self._departure_pending:
            near = self._nearest_object(sample.hand)
            if near is None or near[2] <= cfg.reach_m:
                return []  # still at the grasped object (holding, lifting, placing it)
            self._departure_pending = False
        v = self._velocity(self._history)
        moving = v is not None and np.linalg.norm(v) > cfg.start_speed
        if moving and len(self._objects[0]):
            near = self._nearest_object(sample.hand)
            towards = (near[0] - sample.hand) / max(near[2], 1e-6)
            moving = float(v @ towards) > cfg.approach_fraction * float(np.linalg.norm(v))
        if not moving:
            self._fast_since = None
            return []
        if self._fast_since is None:
            self._fast_since = sample.stamp_ns
        if sample.stamp_ns - self._fast_since < cfg.start_hold_s * 1e9:
            return []
        begin = max(self._fast_since - int(cfg.preroll_s * 1e9), self._last_window_end_ns + 1)
        self._active = [s for s in self._history if s.stamp_ns >= begin]
        self._id = next(self._ids)
        self._rest_since = self._lost_since = None
        self._closest_m = np.inf
        self._distances: deque[tuple[int, float]] = deque()
        self._fast_since = None
        self._settled = False
        return [Started(self._id, self._active[0].stamp_ns)]

    def _running(self, sample: _Sample) -> list[Event]:
        cfg = self.config
        active = self._active
        assert active is not None
        duration_s = (sample.stamp_ns - active[0].stamp_ns) * 1e-9
        if not np.isfinite(sample.hand).all():
            self._lost_since = self._lost_since or sample.stamp_ns
            if (sample.stamp_ns - self._lost_since) * 1e-9 > cfg.max_gap_s:
                return [self._fail(f"hand track lost for more than {cfg.max_gap_s} s", "lost")]
            return []
        self._lost_since = None
        if duration_s > cfg.max_duration_s:
            return [self._fail(f"no end of the demonstration within {cfg.max_duration_s} s", "timeout")]
        near = self._nearest_object(sample.hand)
        if near is not None:
            self._distances.append((sample.stamp_ns, near[2]))
            while sample.stamp_ns - self._distances[0][0] > cfg.speed_window_s * 1e9:
                self._distances.popleft()
            distance = float(np.median([d for _, d in self._distances]))  # one stray hand sample is no withdrawal
            self._closest_m = min(self._closest_m, distance)
            if distance - self._closest_m > cfg.withdraw_m:
                return [self._fail(
                    f"demonstration aborted: the hand withdrew {distance - self._closest_m:.2f} m from the object "
                    "before grasping it", "withdrew")]
        v = self._velocity(active)
        if v is None:
            return []
        speed = float(np.linalg.norm(v))
        arrived = near is None or near[2] <= cfg.reach_m
        if arrived and speed < cfg.settle_speed:
            self._settled = True
        if self._settled and speed > cfg.start_speed:
            return [self._finish(near)]  # the hand moves on (lifts, releases): the grasp was before
        if speed > cfg.rest_speed or not self._fingers_at_rest(active):
            self._rest_since = None
            return []
        self._rest_since = self._rest_since or sample.stamp_ns
        if (sample.stamp_ns - self._rest_since) * 1e-9 < cfg.rest_hold_s:
            return []
        return [self._finish(near)]

    def _fingers_at_rest(self, active: list[_Sample]) -> bool:
        """Mean fingertip speed relative to the hand (least-squares slope over the speed
        window) below ``rest_speed``; True when the fingertips are not tracked."""
        window = int(self.config.speed_window_s * 1e9)
        last = active[-1]
        t, rel = [], []
        for s in reversed(active):
            if last.stamp_ns - s.stamp_ns > window:
                break
            tips = self._fingertips.get(s.stamp_ns)
            if tips is not None and np.isfinite(tips).all() and np.isfinite(s.hand).all():
                t.append(s.stamp_ns * 1e-9)
                rel.append(tips - s.hand)
        if len(t) < 4:
            return True
        tc = np.array(t) - np.mean(t)
        x = np.stack(rel)
        slope = np.einsum("t,tfk->fk", tc, x - x.mean(axis=0)) / float(tc @ tc)
        return bool(np.linalg.norm(slope, axis=1).mean() < self.config.rest_speed)

    def _fail(self, reason: str, code: str) -> Failed:
        event = Failed(self._id, self._last_ns, reason, code)
        self._close_window()
        return event

    def _finish(self, near: tuple[np.ndarray, str, float] | None) -> Event:
        cfg = self.config
        active = self._active
        assert active is not None
        if near is not None and near[2] > cfg.reach_m:
            return self._fail(f"the hand stopped {near[2]:.2f} m from the nearest object "
                              f"(more than {cfg.reach_m} m): it never reached one", "far_from_object")
        stamps = np.array([s.stamp_ns for s in active], dtype=np.int64)
        hand = np.stack([s.hand for s in active])
        hand[implausible_jumps(hand)] = np.nan  # a hand tracker's glitch to another blob is a gap
        tips = np.stack([self._fingertips.get(int(k), np.full((5, 3), np.nan)) for k in stamps])
        t = (stamps - stamps[0]) * 1e-9
        gaps = {"hand": int((~np.isfinite(hand).all(axis=1)).sum()),
                "fingertips": int((~np.isfinite(tips).all(axis=2)).any(axis=1).sum())}
        with np.errstate(invalid="ignore"):
            tips[np.linalg.norm(tips - hand[:, None, :], axis=2) > MAX_FINGERTIP_TO_HAND_M] = np.nan
        for j in range(5):
            tips[~bridgeable_stretch(t, np.isfinite(tips[:, j]).all(axis=1), MAX_GAP_S), j] = np.nan
        seen = np.isfinite(tips).all(axis=2).sum(axis=0)
        if (seen < 2).any():
            missing = ", ".join(FINGER_NAMES[j] for j in np.flatnonzero(seen < 2))
            return self._fail(f"fingertips tracked in fewer than two frames of the demonstration: {missing}",
                              "bad_data")
        received = np.array([int(k) in self._fingertips for k in stamps])
        unseen = self._approach_unseen_m(hand, tips, received)
        gaps["unseen_approach_m"] = round(unseen, 3)
        if unseen > cfg.max_unseen_approach_m:
            return self._fail(f"the fingertips were lost {unseen:.2f} m before the hand came to rest: "
                              "the tracker did not see the grasp", "lost")
        if near is None:  # without objects only the grip pattern tells a grasp from a lift or a return
            closed, why = self._closed(t, hand, tips)
            if not closed:
                return self._fail(why, "no_closure")
        demo = Demonstration(t=t, hand_position=hand, fingertips=tips, source=self.source,
                             hand_length_m=self.hand_length_m,
                             object_position=None if near is None else near[0].copy())
        try:
            demo.validate(allow_gaps=True)
        except DemonstrationError as exc:
            return self._fail(f"unusable tracks: {exc}", "bad_data")
        event = Ended(self._id, self._last_ns, demo, int(stamps[0]), "" if near is None else near[1], gaps)
        self._close_window()
        self._departure_pending = near is not None
        return event

    def _close_window(self) -> None:
        """No later window reaches back into this one (its preroll starts after it)."""
        self._active = None
        self._last_window_end_ns = self._last_ns

    @staticmethod
    def _approach_unseen_m(hand: np.ndarray, tips: np.ndarray, received: np.ndarray) -> float:
        """How far (m) the hand still went after the last frame with any fingertip tracked: the
        distance from the hand there to where it came to rest (0 when the fingertips were seen
        to the end). Only frames whose fingertip message has arrived count (``received``): the
        hand and fingertip tracks come on separate keys, and the last fingertip messages may
        still be on their way when the hand's ends the window."""
        seen = np.flatnonzero(np.isfinite(tips).all(axis=2).any(axis=1) & np.isfinite(hand).all(axis=1))
        rest = np.flatnonzero(np.isfinite(hand).all(axis=1) & received)
        if not len(seen) or not len(rest):
            return 0.0
        return float(np.linalg.norm(hand[rest[-1]] - hand[seen[-1]]))

    def _closed(self, t: np.ndarray, hand: np.ndarray, tips: np.ndarray) -> tuple[bool, str]:
        """The preshape–enclose test: aperture maximum after the hand's speed peak, then closing."""
        valid = np.isfinite(tips).all(axis=(1, 2)) & np.isfinite(hand).all(axis=1)
        if valid.sum() < 5:
            return False, "too few frames with the hand and all fingertips tracked"
        tv, hv = t[valid], hand[valid]
        aperture = grip_aperture(tips[valid] - hv[:, None, :])
        speed = np.linalg.norm(np.gradient(hv, tv, axis=0), axis=1)
        k = max(1, int(round(self.config.speed_window_s / max(np.median(np.diff(tv)), 1e-3))))
        kernel = np.ones(k) / k
        speed = np.convolve(speed, kernel, mode="same")
        aperture = np.convolve(np.pad(aperture, (k // 2, k - 1 - k // 2), mode="edge"), kernel, mode="valid")
        peak_speed, peak_aperture = int(np.argmax(speed)), int(np.argmax(aperture))
        closure = float(aperture[peak_aperture] - aperture[-1])
        if closure < self.config.min_closure_m:
            return False, f"the fingers did not close (aperture fell {closure * 1000:.1f} mm after its maximum)"
        if peak_aperture < peak_speed:
            return False, "the grip opened before the hand's peak speed: a release, not a grasp"
        return True, ""
