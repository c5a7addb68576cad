"""What the learner knows: the library's primitives and the grasp classifier over them (§7.4.1).

The classifier (``grasp.classify.GraspClassifier``) is trained on the segmented, normalised
fingertip trajectories of every demonstration a primitive was learned from. They travel
with each version (payload key ``classifier.trajectories``, each resampled to
``N_FEATURE_POINTS`` × 15), so :meth:`Knowledge.rebuild` restores the classifier from the
library alone, and :meth:`Knowledge.sync` keeps it current from the change feed
(``/v1/events?after=``, prompted by ``gc/library/events``). Versions learned but not yet
delivered (in the outbox) are known locally too, so a second demonstration of a new grasp
made while the library is down updates the first instead of creating a twin.

Deciding what a demonstration teaches (:meth:`Knowledge.decide`):
a label names the grasp type: the demonstration updates the primitive of that type (the
first by name) or creates one named after it. Without a label the classifier decides: a
reacting model names the primitive to update, except that on a known object, with three or more
fingertips seen at the end, a model of another type than the one whose layout on that object is
nearest does not count (:data:`MIN_SEEN_FOR_TYPE_CHECK`); if none reacts, a new primitive is created
with a generated name (``learned-NNN``), tagged with the Table 8.2 type whose fingertip layout
is nearest (``grasp.grasptype``: pairwise distances between the fingertips seen at the end of
the grasp, which need no common hand frame; a fingertip lost then was only carried along with the
hand): when the object is known, among the types annotated on it, each laid out as the
demonstrator's hand grasps that object (the human grasped that object, so a tripod on a cylinder
cannot be a disc's circular power grasp; the executor can only reproduce a type the objects are
annotated for); else among the reference layouts. Nothing
else tells which fingers took part or whether the palm did (thesis A.4 asks the demonstrator),
so such a primitive takes the fingers of that type (a tripod's ring and pinkie stay out of the
grasp rather than being driven onto where the tracker last saw them) and is non-volar (§8.2:
markerless observation cannot tell volar from non-volar). An
update is the mean of the stored and the new parameter set (§7.4.1, ``merge_parameters``).
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass, field

import numpy as np

from grasp import objects, taxonomy
from grasp.classify import (Classification, ClassifierConfig, GraspClassifier, merge_parameters,
                            resample_trajectory)
from grasp.grasptype import nearest_grasp_type, object_layouts, reference_layouts
from grasp.humanhand import HAND_SCALE_RANGE, REFERENCE_HAND_LENGTH, HumanHand
from services.library.client import LibraryClient

log = logging.getLogger("services.learner.knowledge")

HAND_MODEL = "mmm_reference"
"""Primitives are learned on the reference hand (§7.3.2)."""
MIN_SEEN_FOR_TYPE_CHECK = 3
"""Fingertips seen at the end of the grasp for its layout's type to overrule the classifier: on a
known object a reacting model of another type than the layout's nearest does not take the
demonstration (:meth:`Knowledge.decide`). On the learner benchmark's stereo tracks (seeds 0 and 1)
this moved the reproduction from 10.5 / 10.3 mm to 9.3 / 8.5 mm (a tripod no longer averaged into a
thumb-4-finger primitive) and the second-round updates from 0.71 / 0.54 to 0.67 / 0.67. With fewer
seen, the layout is mostly where the tracker last saw the fingers and says little."""
QUATERNION_KEYS = ("start", "goal")
"""Entries of the orientation DMP that are unit quaternions (renormalised after a mean)."""
CLASSIFIER_CONFIG = ClassifierConfig(spread_prior_weight=4)
"""The classifier's meta parameters in the learner: the defaults, with the spread prior
(``ClassifierConfig.spread_prior``) counted as four nearest-own-demonstration distances. Without
it, one early pair of two types merged into one primitive doubled the spread, the support radius
grew and most later types merged into a few primitives. Measured by replaying the learner's
protocol offline on grip-normalised configurations (seeds 10–12, mean second-round own-type
updates): weights 0 / 4 / 8 gave 0.56 / 0.68 / 0.69."""


@dataclass
class KnownPrimitive:
    name: str
    grasp_type: str
    fingers: list[int]
    volar: bool
    payload: dict
    version: int | None = None
    """Latest stored version number; None while only the outbox has it."""

    @property
    def trajectories(self) -> list[np.ndarray]:
        raw = (self.payload.get("classifier") or {}).get("trajectories") or []
        return [np.asarray(tr, float) for tr in raw]


@dataclass(frozen=True)
class Decision:
    """What to do with a learned demonstration."""

    primitive: str
    create: bool
    grasp_type: str
    fingers: list[int]
    volar: bool
    reason: str
    classification: Classification | None = None
    decisions: dict = field(default_factory=dict)


class Knowledge:
    """The learner's local picture of the library plus the classifier trained on it (thread-safe)."""

    def __init__(self) -> None:
        self.primitives: dict[str, KnownPrimitive] = {}
        self.classifier = GraspClassifier(CLASSIFIER_CONFIG)
        self.last_event_id = 0
        self._lock = threading.RLock()

    # ------------------------------------------------------------------ state

    def put(self, name: str, grasp_type: str, fingers: list[int], volar: bool, payload: dict,
            version: int | None) -> None:
        with self._lock:
            self.primitives[name] = KnownPrimitive(name, grasp_type, list(fingers), bool(volar), payload, version)
            self._refit()

    def remove(self, name: str) -> None:
        with self._lock:
            if self.primitives.pop(name, None) is not None:
                self._refit()

    def _refit(self) -> None:
        classifier = GraspClassifier(self.classifier.config)
        for p in sorted(self.primitives.values(), key=lambda p: p.name):
            for tr in p.trajectories:
                if tr.shape == (classifier.config.n_points, 15) and np.isfinite(tr).all():
                    classifier.add(p.name, tr.reshape(-1, 5, 3), refit=False)
        if classifier.n_demonstrations:
            classifier.fit()
        self.classifier = classifier

    # ------------------------------------------------------------------ library

    def rebuild(self, client: LibraryClient) -> None:
        """Replace everything with the library's current primitives (latest versions)."""
        _, last = client.events(0)
        found: dict[str, KnownPrimitive] = {}
        for meta in client.primitives():
            self._fetch(client, meta, found)
        with self._lock:
            pending = {n: p for n, p in self.primitives.items() if p.version is None and n not in found}
            self.primitives = found | pending
            self.last_event_id = last
            self._refit()

    def sync(self, client: LibraryClient) -> list[str]:
        """Apply the change feed since the last sync; returns the primitives that changed."""
        items, last = client.events(self.last_event_id)
        touched = sorted({e["primitive"] for e in items if e.get("primitive")})
        with self._lock:
            for name in touched:
                meta = client.primitive(name)
                if meta is None:
                    self.primitives.pop(name, None)
                    continue
                found: dict[str, KnownPrimitive] = {}
                self._fetch(client, meta, found)
                if name in found:
                    self.primitives[name] = found[name]
            self.last_event_id = last
            if touched:
                self._refit()
        return touched

    @staticmethod
    def _fetch(client: LibraryClient, meta: dict, into: dict[str, KnownPrimitive]) -> None:
        if meta.get("latest_version") is None:
            return
        version = client.version(meta["name"], "latest")
        if version is None:
            return
        into[meta["name"]] = KnownPrimitive(meta["name"], meta["grasp_type"], meta["fingers"], meta["volar"],
                                            version["payload"], version["number"])

    # ------------------------------------------------------------------ decisions

    def latent(self, G: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]] | None:
        """The demonstration's latent trajectory and each primitive's stored ones (for dashboards)."""
        with self._lock:
            if not self.classifier.n_demonstrations:
                return None
            own = self.classifier.latent(resample_trajectory(G, self.classifier.config.n_points))
            known = {p.name: self.classifier.latent(np.concatenate(p.trajectories))
                     for p in self.primitives.values() if p.trajectories}
            return own, known

    def decide(self, G: np.ndarray, label: dict | None, object_id: str = "",
               observed: np.ndarray | None = None, hand_length_m: float = REFERENCE_HAND_LENGTH) -> Decision:
        """Create or update, and which primitive (see the module docstring); ``G`` is normalised
        to the reference hand; ``object_id`` is the demonstrated object's catalog id, or empty when
        unknown; ``observed`` (5,) bool marks the fingertips seen at the end of the grasp (the
        nearest type of a new grasp compares those); ``hand_length_m`` is the demonstrator's (the
        nearest type on a known object compares layouts on a hand of that size)."""
        with self._lock:
            if label and label.get("grasp_type"):
                gt = label["grasp_type"]
                fingers, volar = _label_fingers(label, gt)
                same = sorted(p.name for p in self.primitives.values() if p.grasp_type == gt)
                if same:
                    p = self.primitives[same[0]]
                    return Decision(p.name, False, p.grasp_type, p.fingers, p.volar, f"label {gt}")
                return Decision(self._free_name(gt.replace("_", "-")), True, gt, fingers, volar, f"label {gt}")
            result = self.classifier.classify(G)
            gt, among = new_grasp_type(G[-1], object_id, observed, hand_length_m)
            reacting = [name for name in result.reacting if name in self.primitives]
            seen = 5 if observed is None else int(np.count_nonzero(observed))
            if among and seen >= MIN_SEEN_FOR_TYPE_CHECK:
                reacting = [name for name in reacting if self.primitives[name].grasp_type == gt]
            if reacting:
                p = self.primitives[max(reacting, key=lambda name: result.decisions[name])]
                return Decision(p.name, False, p.grasp_type, p.fingers, p.volar,
                                f"classified as {p.name}", result, result.decisions)
            fingers, _ = _label_fingers({}, gt)
            why = "no model reacted" if not result.reacting else \
                f"only models of other types reacted ({', '.join(result.reacting)})"
            return Decision(self._free_name("learned"), True, gt, fingers, False,
                            f"{why}: new grasp (nearest type{among}: {gt})", result, result.decisions)

    def _free_name(self, stem: str) -> str:
        n = 1
        while True:
            name = stem if stem != "learned" and n == 1 else f"{stem}-{n:03d}"
            if name not in self.primitives:
                return name
            n += 1


def _label_fingers(label: dict, grasp_type: str) -> tuple[list[int], bool]:
    g = taxonomy.grasp_type(grasp_type)
    fingers = label.get("fingers") or [i for i, used in enumerate(g.fingers_involved) if used]
    volar = label.get("volar")
    return [int(f) for f in fingers], bool(g.volar if volar is None else volar)


def new_grasp_type(final_configuration: np.ndarray, object_id: str, observed: np.ndarray | None,
                   hand_length_m: float) -> tuple[str, str]:
    """The type of a new grasp (``grasp.grasptype.nearest_grasp_type``) from its final
    configuration (5, 3, reference hand): among the layouts annotated on the demonstrated object
    on a hand of ``hand_length_m`` when the object is known, else among the reference layouts;
    and the words the decision's reason gives for the choice."""
    catalog = objects.catalog()
    if object_id not in catalog:
        return nearest_grasp_type(final_configuration, reference_layouts(), observed), ""
    scale = float(np.clip(hand_length_m / REFERENCE_HAND_LENGTH, *HAND_SCALE_RANGE))
    layouts = object_layouts(catalog[object_id], HumanHand(scale))
    return (nearest_grasp_type(final_configuration * scale, layouts, observed),
            f" among the layouts annotated on {object_id}")


def mean_parameter_sets(stored: object, new: object, key: str = "") -> object:
    """The §7.4.1 update of a primitive's JSON parameter set: element-wise mean of every numeric
    entry both sets share with the same shape (``merge_parameters``); everything else (grasp
    type, fingers involved, volar, names) is kept from the stored primitive."""
    if isinstance(stored, dict) and isinstance(new, dict):
        out = {}
        for k, v in stored.items():
            out[k] = mean_parameter_sets(v, new[k], k) if k in new else v
        return out
    if isinstance(stored, bool) or isinstance(new, bool):
        return stored
    if isinstance(stored, (int, float)) and isinstance(new, (int, float)):
        return float(merge_parameters(np.array([stored]), np.array([new]))[0])
    if isinstance(stored, list) and isinstance(new, list):
        try:
            a, b = np.asarray(stored), np.asarray(new)
        except ValueError:  # ragged lists
            return stored
        if a.shape != b.shape or a.dtype.kind != "f" or b.dtype.kind not in "fiu":
            return stored  # booleans, indices, names: kept from the stored primitive
        mean = merge_parameters(a, b)
        if key in QUATERNION_KEYS and mean.shape == (4,):
            mean = mean / max(np.linalg.norm(mean), 1e-12)
        return mean.tolist()
    return stored
