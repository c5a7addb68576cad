"""The learner's Rerun logs land in a recording (an .rrd file here)."""

from __future__ import annotations

import rerun as rr

from services.learner.core import Learner
from services.learner.detect import DemonstrationDetector, Ended
from services.learner.knowledge import Knowledge
from services.learner.outbox import Outbox
from tests.learner_fixtures import feed, grasp_demo, track_stream


def test_learning_logs_events_paths_and_latent_points(tmp_path):
    path = tmp_path / "learner.rrd"
    recording = rr.RecordingStream("graspcycle-test", make_default=False, make_thread_default=False)
    recording.save(str(path))
    events = []
    learner = Learner(Knowledge(), Outbox(tmp_path / "outbox.db"), events.append, recording=recording)
    detector = DemonstrationDetector()
    for seed in range(2):
        ended = [e for e in feed(detector, track_stream(grasp_demo(rate_hz=25, noise_m=0.002, seed=seed),
                                                        t0_ns=seed * 10**10)) if isinstance(e, Ended)][0]
        outcome = learner.learn(ended.demonstration, ended.demonstration_id, label={"grasp_type": "tripod"})
        assert not outcome.failed, outcome.failed
    recording.flush()
    recording.disconnect()
    data = path.read_bytes()
    assert len(data) > 10_000
    for entity in (b"logs/learner", b"plots/estimator_residual", b"hand_frame/estimated", b"hand_frame/observed", b"learner/latent/tripod",
                   b"observed/0"):
        assert entity in data, entity
    assert [e.kind for e in events] == ["segmented", "classified"] * 2
