"""The learner service end to end: a real zenoh router, the real library server, track streams
published as perception publishes them, one frame after the other (stamp by stamp)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from proto import DemonstrationLabel, LearnerEvent, bus, keys
from services.base import Service, parse_config
from services.learner.__main__ import OUTBOX_FILE, add_arguments, run
from services.library.client import LibraryClient
from services.learner.outbox import Outbox
from services.library.testing import LibraryServer
from tests.learner_fixtures import grasp_demo, track_stream
from tests.support.net import free_endpoint


class LearnerProcess:
    """The learner's ``run`` on a Service of its own, in a thread (as ``main`` runs it)."""

    def __init__(self, endpoint: str, data_dir, library: LibraryServer):
        argv = ["--router", endpoint, "--data-dir", str(data_dir), "--library-url", library.url,
                "--library-token", library.token, "--sync-period", "0.5"]
        self.service = Service(parse_config("learner", argv, add_arguments))
        self.thread = threading.Thread(target=run, args=(self.service,), daemon=True)
        self.thread.start()

    def wait_ready(self, session, timeout_s: float = 15.0) -> None:
        """Until the label queryable answers (the service has declared everything); the probe
        is an invalid label, which the learner refuses and does not keep."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                bus.request(session, keys.learner_label(), DemonstrationLabel(grasp_type="no_such_grasp"),
                            DemonstrationLabel, timeout_s=1.0)
            except bus.QueryError as exc:
                if "unknown grasp type" in str(exc):
                    return
                if time.monotonic() > deadline:
                    raise

    def stop(self) -> None:
        self.service.stopping.set()
        self.thread.join(timeout=20)
        assert not self.thread.is_alive()
        self.service.close()


class Bench:
    """Router, observer session with publishers of perception's keys, and the learner's event log."""

    def __init__(self) -> None:
        self.endpoint = free_endpoint()
        self.router = bus.Router([self.endpoint]).start()
        self.session = bus.open_session([self.endpoint])
        self.events: list[LearnerEvent] = []
        bus.subscribe(self.session, keys.learner_events(), LearnerEvent, lambda m, k: self.events.append(m))
        self.publishers = {t: bus.Publisher(self.session, keys.perception(t)) for t in ("hand", "fingertips", "objects")}

    def publish(self, messages: list) -> None:
        for m in messages:
            track = {"HandTrack": "hand", "FingertipTrack": "fingertips", "ObjectTrack": "objects"}[m.TYPE]
            self.publishers[track].put(m)
            if track == "hand":
                time.sleep(0.002)

    def wait_for(self, kind: str, count: int = 1, timeout_s: float = 60.0) -> list[LearnerEvent]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            found = [e for e in self.events if e.kind == kind]
            if len(found) >= count:
                return found
            time.sleep(0.05)
        raise AssertionError(f"no {count}× {kind} within {timeout_s} s; events: "
                             f"{[(e.kind, e.reason) for e in self.events]}")

    def close(self) -> None:
        self.session.close()
        self.router.stop()


@pytest.fixture
def bench():
    b = Bench()
    yield b
    b.close()


@pytest.fixture
def library(tmp_path):
    with LibraryServer(tmp_path / "library") as server:
        yield server


def stereo_demo(seed: int = 0):
    return grasp_demo(rate_hz=25.0, noise_m=0.002, seed=seed)


def test_labelled_demonstration_gives_one_version_with_its_provenance(bench, library, tmp_path):
    learner = LearnerProcess(bench.endpoint, tmp_path / "learner", library)
    try:
        learner.wait_ready(bench.session)
        with pytest.raises(bus.QueryError, match="unknown grasp type"):
            bus.request(bench.session, keys.learner_label(), DemonstrationLabel(grasp_type="jazz_hands"),
                        DemonstrationLabel)
        reply = bus.request(bench.session, keys.learner_label(),
                            DemonstrationLabel(grasp_type="tripod", object_id="sphere_small"), DemonstrationLabel)
        assert reply.grasp_type == "tripod"
        demo = stereo_demo()
        bench.publish(track_stream(demo, t0_ns=1_000_000_000))
        created = bench.wait_for("primitive_created")[0]
        order = [e.kind for e in bench.events]
        assert order == ["demonstration_started", "demonstration_ended", "segmented", "classified",
                         "primitive_created"], order
        assert created.primitive == "tripod" and created.version == 1
        assert created.detail["latency_s"] > 0
    finally:
        learner.stop()
    client = LibraryClient(library.url, library.token)
    primitives = client.primitives()
    assert [(p["name"], p["grasp_type"], p["fingers"], p["latest_version"]) for p in primitives] == [
        ("tripod", "tripod", [0, 1, 2], 1)]
    version = client.version("tripod", 1)
    assert version["producer"] == "learner" and len(version["demonstrations"]) == 1
    assert version["payload"]["vsg"]["fingers_involved"] == [True, True, True, False, False]
    record = client.demonstration(version["demonstrations"][0])
    assert record["source"] == "online" and record["modality"] == "markerless_stereo"
    assert record["object_id"] == "sphere_small"
    data = record["data"]
    assert data["label"]["grasp_type"] == "tripod"
    stored = np.array(data["demonstration"]["fingertips"], float)
    first = int(round((data["t0_ns"] - 1_000_000_000) / 4e7))
    seen = np.isfinite(stored).all(axis=(1, 2))  # a frame whose track message had not arrived is a stored gap
    assert seen.mean() >= 0.9
    assert np.allclose(stored[seen], demo.fingertips[first:first + len(stored)][seen], atol=1e-6)
    assert np.allclose(data["demonstration"]["hand_position"], demo.hand_position[first:first + len(stored)], atol=1e-6)
    seg = data["segmentation"]
    assert seg["start"] < seg["pre"] < seg["end"] < len(stored)
    client.close()


def test_malformed_stream_fails_and_the_next_demonstration_still_works(bench, library, tmp_path):
    learner = LearnerProcess(bench.endpoint, tmp_path / "learner", library)
    try:
        learner.wait_ready(bench.session)
        bench.session.put(keys.perception("hand"), b"\xc1 garbage")
        bench.session.put(keys.perception("fingertips"), LearnerEvent(kind="failed").encode())
        broken = track_stream(stereo_demo(), t0_ns=1_000_000_000, lost_fingers=slice(0, 10_000))
        bench.publish(broken)
        failed = bench.wait_for("failed")[0]
        assert "fingertip" in failed.reason
        bench.publish(track_stream(stereo_demo(1), t0_ns=10_000_000_000))
        created = bench.wait_for("primitive_created")[0]
        assert created.primitive.startswith("learned-")
        assert learner.service.counters.dropped >= 2
    finally:
        learner.stop()


def test_library_down_during_learning_gives_exactly_one_version(bench, library, tmp_path):
    data_dir = tmp_path / "learner"
    learner = LearnerProcess(bench.endpoint, data_dir, library)
    try:
        learner.wait_ready(bench.session)
        time.sleep(0.5)  # knowledge rebuilt from the (empty) library
        library.stop()
        bench.publish(track_stream(stereo_demo(), t0_ns=1_000_000_000))
        bench.wait_for("classified")
        time.sleep(1.0)
        assert not [e for e in bench.events if e.kind.startswith("primitive_")]
    finally:
        learner.stop()
    pending = Outbox(data_dir / OUTBOX_FILE)
    assert len(pending.pending()) == 1 and pending.pending()[0].attempts >= 1
    pending.close()
    library.start()
    learner = LearnerProcess(bench.endpoint, data_dir, library)  # a restarted learner resends
    try:
        created = bench.wait_for("primitive_created", timeout_s=30)[0]
        time.sleep(1.0)
        assert len([e for e in bench.events if e.kind.startswith("primitive_")]) == 1
    finally:
        learner.stop()
    client = LibraryClient(library.url, library.token)
    assert [p["name"] for p in client.primitives()] == [created.primitive]
    assert [v["number"] for v in client.versions(created.primitive)] == [1]
    client.close()
