"""One-shot learning of one demonstration into a library job (thesis §7.4, DESIGN §5 learner).

:class:`Learner` is shared by the online service and the batch import. For a cut-out
demonstration it: prepares it (``grasp.learn.prepare_demonstration``: gap filling, hand frame,
segmentation, normalisation), decides create or update from the normalised fingertip
trajectories (``Knowledge.decide``, the SVM classifier of §7.4.1), learns the primitive once,
with the grasp type and fingers of that decision (``grasp.learn.learn_prepared``: VSG
estimation, hand-approach DMP; prepared again only when the decision's type or fingers differ
from the label's), averages with the stored parameter set for an update, and puts
the result with the demonstration (provenance) into the durable outbox.
:meth:`Learner.deliver` sends pending jobs. Every step is a :class:`proto.LearnerEvent`
(through ``publish``) and, when dashboards are on, a Rerun log.
No exception escapes: a demonstration that cannot be learned is a ``failed`` event and
nothing is stored.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from grasp.classify import resample_trajectory
from grasp.demo import Demonstration, DemonstrationError
from grasp.learn import LearnedPrimitive, demonstrated_hand_length, learn_prepared, prepare_demonstration
from grasp.vsg import VSGParameters
from proto import LearnerEvent
from services.learner import dashboard
from services.learner.knowledge import HAND_MODEL, Decision, Knowledge, mean_parameter_sets
from services.library.client import LibraryClient
from services.learner.outbox import Delivery, Job, Outbox

log = logging.getLogger("services.learner")

PRODUCER = "learner"
MODALITY = {"stereo": "markerless_stereo", "mocap": "mocap", "synthetic": "simulation"}


@dataclass
class Outcome:
    """What :meth:`Learner.learn` did with one demonstration."""

    demonstration_id: str
    job: Job | None = None
    decision: Decision | None = None
    learned: LearnedPrimitive | None = None
    failed: str = ""
    timings: dict = field(default_factory=dict)


class Learner:
    """``estimate_hand_length``: the demonstrator's hand was not measured (online, markerless),
    so every demonstration's hand length is estimated from its relaxed hand before the reach
    (``grasp.learn.demonstrated_hand_length``, §7.3.2) instead of the one it carries."""

    def __init__(self, knowledge: Knowledge, outbox: Outbox, publish: Callable[[LearnerEvent], None],
                 robot: str = "armar3b", recording=None, estimate_hand_length: bool = False):
        self.estimate_hand_length = estimate_hand_length
        self.knowledge = knowledge
        self.outbox = outbox
        self.publish = publish
        self.robot = robot
        self.recording = recording

    def event(self, kind: str, demonstration_id: str, stamp_ns: int = 0, **fields) -> None:
        message = LearnerEvent(kind=kind, demonstration_id=demonstration_id, stamp_ns=stamp_ns, **fields)
        try:
            self.publish(message)
        except Exception:  # a publishing problem must not lose the learning
            log.exception("could not publish %s event", kind)
        if self.recording is not None:
            dashboard.log_event(self.recording, message)

    def learn(self, demo: Demonstration, demonstration_id: str, *, label: dict | None = None,
              object_id: str = "", source: str = "online", provenance: dict | None = None,
              stamp_ns: int = 0, ended_wall: float | None = None) -> Outcome:
        """Learn ``demo`` and queue the result; a failure is a ``failed`` event, never an exception."""
        ended_wall = time.time() if ended_wall is None else ended_wall
        outcome = Outcome(demonstration_id)
        try:
            self._learn(demo, outcome, label, object_id, source, provenance or {}, stamp_ns, ended_wall)
        except (DemonstrationError, ValueError, np.linalg.LinAlgError) as exc:
            outcome.failed = f"{type(exc).__name__}: {exc}"
        except Exception as exc:  # a bug in the science must not take the service down
            log.exception("learning %s failed", demonstration_id)
            outcome.failed = f"internal error: {type(exc).__name__}: {exc}"
        if outcome.failed:
            self.event("failed", demonstration_id, stamp_ns, reason=outcome.failed)
        return outcome

    def _learn(self, demo: Demonstration, outcome: Outcome, label: dict | None, object_id: str,
               source: str, provenance: dict, stamp_ns: int, ended_wall: float) -> None:
        did = outcome.demonstration_id
        t0 = time.perf_counter()
        if self.estimate_hand_length:
            demo = replace(demo, hand_length_m=demonstrated_hand_length(demo))
        label_type = (label or {}).get("grasp_type") or demo.label or None
        if label_type and not label:
            label = {"grasp_type": label_type}
        prepared = prepare_demonstration(demo, grasp_type=label_type, fingers_involved=_fingers_mask(label))
        seg = prepared.segmentation
        self.event("segmented", did, stamp_ns, detail={
            "t_start": seg.t_start, "t_pre": seg.t_pre, "t_end": seg.t_end,
            "frames": seg.end - seg.start + 1, "tend_rule": prepared.tend_rule,
            "closing_tracked": np.round(prepared.closing_tracked, 3).tolist(),
            "observed_at_end": prepared.observed_at_end.tolist()})
        decision = self.knowledge.decide(prepared.fingertips, label, object_id,
                                         prepared.observed_at_end, demo.hand_length_m)
        wanted = np.zeros(5, bool)
        wanted[decision.fingers] = True
        if decision.grasp_type != label_type or not np.array_equal(wanted, prepared.geometry.fingers_involved):
            prepared = prepare_demonstration(demo, grasp_type=decision.grasp_type, fingers_involved=wanted)
        learned = learn_prepared(prepared)
        outcome.timings["learn_s"] = time.perf_counter() - t0
        seg = learned.segmentation
        learned.vsg = learned.vsg.replace(grasp_type=decision.grasp_type, volar=decision.volar)
        outcome.learned, outcome.decision = learned, decision
        self.event("classified", did, stamp_ns, primitive=decision.primitive, reason=decision.reason,
                   detail={"create": decision.create, "grasp_type": decision.grasp_type,
                           "decisions": {k: float(v) for k, v in decision.decisions.items()}})
        if self.recording is not None:
            dashboard.log_learning(self.recording, did, demo, learned, self.knowledge.latent(learned.fingertips_reference))
        payload = self._payload(learned, decision)
        primitive_body = None
        if decision.create:
            primitive_body = {"name": decision.primitive, "grasp_type": decision.grasp_type,
                              "fingers": decision.fingers, "volar": decision.volar, "hand_model": HAND_MODEL,
                              "description": f"learned by the learner from {source} demonstration {did}",
                              "tags": [source.replace("_", "-")]}
        demonstration_body = {
            "source": source, "robot": self.robot, "object_id": object_id or "unknown",
            "modality": MODALITY.get(demo.source, "simulation"),
            "data": _rounded({"demonstration_id": did, "demonstration": demo.to_dict(),
                              "segmentation": seg.to_dict(), **provenance})}
        version_body = {"payload": payload, "producer": PRODUCER, "status": "candidate",
                        "metrics": _rounded({"estimation_residual_rms": learned.diagnostics.get(
                            "estimation", {}).get("residual_rms", 0.0), "learn_time_s": time.perf_counter() - t0,
                            "closing_tracked_frac": float(prepared.closing_tracked[wanted].mean())})}
        meta = {"demonstration_id": did, "ended_wall": ended_wall, "create": decision.create, "stamp_ns": stamp_ns}
        self.knowledge.put(decision.primitive, decision.grasp_type, decision.fingers, decision.volar, payload,
                           None if decision.create else self.knowledge.primitives[decision.primitive].version)
        outcome.job = self.outbox.add(decision.primitive, primitive_body, demonstration_body, version_body, meta)
        outcome.timings["total_s"] = time.perf_counter() - t0

    def _payload(self, learned: LearnedPrimitive, decision: Decision) -> dict:
        """The version payload: library envelope + grasp-core JSON of VSG and DMPs (+ classifier data)."""
        d = learned.to_dict()
        new = {"grasp_type": decision.grasp_type, "fingers": decision.fingers, "volar": decision.volar,
               "hand_model": HAND_MODEL, "vsg": d["vsg"],
               "dmp": {"position": d["hand_dmp"], "orientation": d["orientation_dmp"]},
               "segmentation": d["segmentation"], "hand_length_m": d["hand_length_m"]}
        trajectory = resample_trajectory(learned.fingertips_reference).tolist()
        if decision.create:
            return _rounded(new | {"classifier": {"trajectories": [trajectory]}, "demonstrations_merged": 1})
        stored = self.knowledge.primitives[decision.primitive].payload
        merged = mean_parameter_sets({k: v for k, v in stored.items() if k in ("vsg", "dmp")},
                                     {"vsg": new["vsg"], "dmp": new["dmp"]})
        VSGParameters.from_dict(merged["vsg"])  # the mean must still be a valid VSG instance
        trajectories = (stored.get("classifier") or {}).get("trajectories", []) + [trajectory]
        return _rounded(dict(stored, vsg=merged["vsg"], dmp=merged["dmp"], segmentation=new["segmentation"],
                             classifier={"trajectories": trajectories},
                             demonstrations_merged=int(stored.get("demonstrations_merged", 1)) + 1))

    def deliver(self, client: LibraryClient) -> list[Delivery]:
        """Send pending jobs in order until one cannot be delivered now; report each outcome."""
        results = []
        for job in self.outbox.pending():
            result = self.outbox.deliver(job, client)
            results.append(result)
            did = job.meta.get("demonstration_id", "")
            if result.ok:
                known = self.knowledge.primitives.get(job.primitive)
                if known is not None and known.version is None:
                    known.version = result.job.version_number
                latency = time.time() - float(job.meta.get("ended_wall", time.time()))
                kind = "primitive_created" if job.creates_primitive else "primitive_updated"
                self.event(kind, did, int(job.meta.get("stamp_ns", 0)), primitive=job.primitive,
                           version=result.job.version_number or 0,
                           detail={"latency_s": latency, "attempts": result.job.attempts,
                                   "library_demonstration": result.job.demonstration_ref or 0})
            elif result.rejected:
                if job.creates_primitive:
                    self.knowledge.remove(job.primitive)
                self.event("failed", did, int(job.meta.get("stamp_ns", 0)), primitive=job.primitive,
                           reason=f"the library rejected the version: {result.error}")
            else:
                break
        return results


def _fingers_mask(label: dict | None) -> np.ndarray | None:
    if not label or not label.get("fingers"):
        return None
    mask = np.zeros(5, bool)
    mask[list(label["fingers"])] = True
    return mask


def _rounded(value: object, digits: int = 6) -> object:
    """JSON with floats rounded to micrometres/microseconds (smaller provenance, same content)."""
    if isinstance(value, float):
        return round(value, digits)
    if isinstance(value, dict):
        return {k: _rounded(v, digits) for k, v in value.items()}
    if isinstance(value, list):
        return [_rounded(v, digits) for v in value]
    return value
