"""``python -m services.learner``: one-shot online learning from perception's tracks (DESIGN §5).

Subscribes to ``perception/hand``, ``perception/fingertips`` and ``perception/objects``,
cuts demonstrations out of the streams (:mod:`services.learner.detect`), learns each one
(:mod:`services.learner.core`) on a worker thread and delivers the results to the library
through the durable outbox (``learner_outbox.db`` in the data folder), retrying with backoff
while the library is down. The classifier is rebuilt from the library at start and kept
current from ``gc/library/events`` (and the ``/v1/events`` feed it points to). A label for
the next demonstration is given on the ``learner/label`` queryable (DemonstrationLabel).
Every step is a LearnerEvent on ``learner/events``.
"""

from __future__ import annotations

import argparse
import os
import queue
import threading
import time

from grasp import learn as grasp_learning
from grasp.humanhand import REFERENCE_HAND_LENGTH
from proto import DemonstrationLabel, FingertipTrack, HandTrack, LibraryEvent, ObjectTrack, keys
from services.base import Service, main
from services.dashboard import open_recording
from services.learner.core import Learner
from services.learner.detect import DemonstrationDetector, DetectorConfig, Ended, Failed, Started
from services.learner.knowledge import Knowledge
from services.library.client import DEFAULT_URL, LibraryClient, LibraryError
from services.learner.outbox import Backoff, Outbox

OUTBOX_FILE = "learner_outbox.db"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--library-url", default=os.environ.get("GC_LIBRARY_URL", DEFAULT_URL),
                        help="library base URL [GC_LIBRARY_URL]")
    parser.add_argument("--library-token", default=os.environ.get("GC_LIBRARY_TOKEN", ""),
                        help="library bearer token with write scope [GC_LIBRARY_TOKEN]")
    parser.add_argument("--hand-length", type=float,
                        default=float(os.environ["GC_LEARNER_HAND_LENGTH"]) if os.environ.get("GC_LEARNER_HAND_LENGTH")
                        else None,
                        help="demonstrator hand length in metres, for normalisation; default: estimated from "
                             "each demonstration's relaxed hand before the reach [GC_LEARNER_HAND_LENGTH]")
    parser.add_argument("--max-duration", type=float, default=DetectorConfig.max_duration_s,
                        help="longest demonstration in seconds before it counts as aborted")
    parser.add_argument("--sync-period", type=float, default=5.0,
                        help="seconds between change-feed polls when no library event arrives")


class LabelBook:
    """The label announced for the next demonstration; taken by the next one that ends."""

    def __init__(self) -> None:
        self._label: dict | None = None
        self._lock = threading.Lock()

    def offer(self, message: DemonstrationLabel) -> DemonstrationLabel:
        from grasp.taxonomy import grasp_type

        grasp_type(message.grasp_type)  # ValueError → error reply naming the known ids
        with self._lock:
            self._label = {"grasp_type": message.grasp_type, "fingers": list(message.fingers),
                           "volar": None if not message.palm else message.palm == "yes",
                           "object_id": message.object_id}
        return message

    def take(self) -> dict | None:
        with self._lock:
            label, self._label = self._label, None
            return label


def run(service: Service) -> None:
    extra = service.config.extra
    events = service.publisher(keys.learner_events(service.robot))
    recording = open_recording(service.config)
    knowledge = Knowledge()
    outbox = Outbox(service.config.data_dir / OUTBOX_FILE)
    client = LibraryClient(extra.library_url, extra.library_token)
    learner = Learner(knowledge, outbox, events.put, service.robot, recording,
                      estimate_hand_length=extra.hand_length is None)
    detector = DemonstrationDetector(DetectorConfig(max_duration_s=extra.max_duration),
                                     source="stereo", hand_length_m=extra.hand_length or REFERENCE_HAND_LENGTH,
                                     id_prefix=f"{service.robot}-{int(time.time())}")
    labels = LabelBook()
    work: queue.Queue[Ended | None] = queue.Queue()
    wake = threading.Event()
    sync_needed = threading.Event()
    lock = threading.Lock()

    def handle(decided: list) -> None:
        if not decided:
            return
        for e in decided:
            if isinstance(e, Started):
                learner.event("demonstration_started", e.demonstration_id, e.stamp_ns)
            elif isinstance(e, Failed):
                learner.event("failed", e.demonstration_id, e.stamp_ns, reason=e.reason, detail={"code": e.code})
            elif isinstance(e, Ended):
                learner.event("demonstration_ended", e.demonstration_id, e.stamp_ns,
                              detail={"frames": e.demonstration.n_frames, "gaps": e.gaps, "object": e.object_label})
                work.put(e)
        service.detail.update(pending_jobs=len(outbox.pending()), primitives=len(knowledge.primitives),
                              out_of_order=detector.out_of_order)

    def on_hand(m: HandTrack, _key: str) -> None:
        with lock:
            decided = detector.on_hand(m.stamp_ns, m.position, m.lost)
        handle(decided)

    def on_fingertips(m: FingertipTrack, _key: str) -> None:
        with lock:
            detector.on_fingertips(m.stamp_ns, m.position, m.lost)

    def on_objects(m: ObjectTrack, _key: str) -> None:
        with lock:
            detector.on_objects(m.center, m.labels)

    def on_library(_m: LibraryEvent, _key: str) -> None:
        sync_needed.set()
        wake.set()

    def learn_worker() -> None:
        while True:
            ended = work.get()
            if ended is None:
                return
            label = labels.take()
            object_id = (label or {}).get("object_id") or ended.object_label
            learner.learn(ended.demonstration, ended.demonstration_id, label=label, object_id=object_id,
                          source="online", stamp_ns=ended.stamp_ns,
                          provenance={"t0_ns": ended.t0_ns, "gaps": ended.gaps, "label": label,
                                      "robot": service.robot})
            wake.set()

    def delivery_worker() -> None:
        backoff = Backoff()
        rebuilt = False
        last_sync = 0.0
        while not service.stopping.is_set():
            try:
                results = learner.deliver(client)  # the outbox first: nothing learned waits for a sync
                if results and not results[-1].ok and not results[-1].rejected:
                    raise LibraryError(results[-1].error)
                if not rebuilt:
                    knowledge.rebuild(client)
                    rebuilt = True
                    service.log.info("knowledge rebuilt: %d primitives", len(knowledge.primitives))
                elif sync_needed.is_set() or time.monotonic() - last_sync > extra.sync_period:
                    sync_needed.clear()
                    knowledge.sync(client)
                    last_sync = time.monotonic()
                backoff.reset()
                wake.wait(timeout=extra.sync_period)
                wake.clear()
            except LibraryError as exc:
                delay = backoff.failed()
                service.log.warning("library unavailable (%s); retrying in %.1f s", exc, delay)
                wake.wait(delay)  # a new job or a library event cuts the wait short
                wake.clear()

    threads = [threading.Thread(target=learn_worker, name="learn", daemon=True),
               threading.Thread(target=delivery_worker, name="deliver", daemon=True)]
    for t in threads:
        t.start()
    subscriptions = [
        service.subscribe(keys.perception("hand", service.robot), HandTrack, on_hand),
        service.subscribe(keys.perception("fingertips", service.robot), FingertipTrack, on_fingertips),
        service.subscribe(keys.perception("objects", service.robot), ObjectTrack, on_objects),
        service.subscribe(keys.library_events(), LibraryEvent, on_library),
        service.serve(keys.learner_label(service.robot), DemonstrationLabel, labels.offer),
    ]
    service.stopping.wait()
    wake.set()
    for s in subscriptions:
        s.undeclare()
    work.put(None)
    wake.set()
    for t in threads:
        t.join(timeout=10)
    client.close()
    outbox.close()


if __name__ == "__main__":
    raise SystemExit(main("learner", run, add_arguments=add_arguments, description=__doc__,
                         warm_ups={"learning": grasp_learning.warm_up}))
