"""The learner reports how much of the closing it saw, and keeps it with the stored version."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from bench.demos import synthetic_demo
from grasp.learn import prepare_demonstration
from services.learner.core import Learner
from services.learner.knowledge import Knowledge
from services.learner.outbox import Outbox


def test_a_closing_seen_in_part_is_reported_with_the_event_and_the_version(tmp_path):
    """Thumb and index lost from the middle of the closing until after Tend: the
    segmented event says which fingertips were tracked how much of Tpre..Tend and which were
    seen at Tend, and the version's metrics carry the involved fingers' tracked fraction."""
    sd = synthetic_demo("tripod", 11, "stereo")
    seg = prepare_demonstration(sd.demo, grasp_type="tripod").segmentation
    tips = sd.demo.fingertips.copy()
    lost = (sd.demo.t > 0.5 * (seg.t_pre + seg.t_end)) & (sd.demo.t < seg.t_end + 0.3)
    tips[lost, :2] = np.nan
    demo = replace(sd.demo, fingertips=tips)
    events = []
    learner = Learner(Knowledge(), Outbox(tmp_path / "outbox.db"), events.append)
    outcome = learner.learn(demo, "d1", label={"grasp_type": "tripod"})
    assert not outcome.failed, outcome.failed
    segmented = next(e for e in events if e.kind == "segmented")
    tracked = np.array(segmented.detail["closing_tracked"])
    assert np.all(tracked[:2] < 0.75) and np.all(tracked[2:] == 1.0)
    assert segmented.detail["observed_at_end"] == [False, False, True, True, True]
    metrics = outcome.job.version_body["metrics"]
    assert 0.0 < metrics["closing_tracked_frac"] < 1.0
