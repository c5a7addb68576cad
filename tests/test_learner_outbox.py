"""The durable outbox against a real library: answers lost after the library committed are
replayed (same Idempotency-Key), so every job is stored exactly once; 4xx rejects the job."""

from __future__ import annotations

from services.library.client import LibraryClient
from services.learner.outbox import Backoff, Outbox
from services.library.testing import LibraryServer
from tests.test_learner_knowledge import _payload, _trajectory


def _job(outbox: Outbox, name: str, create: bool = True, layout: str = "pinch"):
    payload = _payload("pinch", _trajectory(layout))
    primitive = {"name": name, "grasp_type": "pinch", "fingers": [0, 1], "volar": False,
                 "hand_model": "mmm_reference"} if create else None
    demonstration = {"source": "online", "robot": "armar3b", "object_id": "box_small",
                     "modality": "markerless_stereo", "data": {"frames": [1, 2, 3], "name": name}}
    return outbox.add(name, primitive, demonstration, {"payload": payload, "producer": "learner"},
                      {"demonstration_id": name})


def test_lost_answers_are_replayed_and_each_job_is_stored_once(tmp_path):
    with LibraryServer(tmp_path / "library") as library:
        client = LibraryClient(library.url, library.token)
        outbox = Outbox(tmp_path / "outbox.db")
        job = _job(outbox, "pinch-a")
        # the first attempt reached the library, but the learner died before it saw the answers
        first = client.create_demonstration(job.demonstration_body, f"{job.job_id}-demonstration")
        client.create_primitive(job.primitive_body, f"{job.job_id}-primitive")
        version = client.create_version("pinch-a", dict(job.version_body, demonstrations=[first["id"]]),
                                        f"{job.job_id}-version")
        outbox.close()
        outbox = Outbox(tmp_path / "outbox.db")  # restarted: the job is still pending
        (pending,) = outbox.pending()
        result = outbox.deliver(pending, client)
        assert result.ok and result.job.version_number == version["number"] == 1
        assert result.job.demonstration_ref == first["id"]
        assert [v["number"] for v in client.versions("pinch-a")] == [1]
        assert outbox.pending() == []

        second = _job(outbox, "pinch-a", create=False, layout="tripod")  # new content: a new version
        assert outbox.deliver(second, client).job.version_number == 2

        orphan = _job(outbox, "no-such-primitive", create=False)
        rejected = outbox.deliver(orphan, client)
        assert rejected.rejected and "404" in rejected.error
        assert [j.state for j in outbox.jobs()] == ["done", "done", "rejected"]
        outbox.close()
        client.close()


def test_unreachable_library_keeps_the_job_and_backoff_grows(tmp_path):
    outbox = Outbox(tmp_path / "outbox.db")
    job = _job(outbox, "pinch-b")
    client = LibraryClient("http://127.0.0.1:9", "token")
    result = outbox.deliver(job, client)
    assert not result.ok and not result.rejected and "ConnectError" in result.error
    assert outbox.get(job.job_id).attempts == 1 and outbox.get(job.job_id).state == "pending"
    backoff = Backoff(0.2, 1.0)
    assert [backoff.failed() for _ in range(5)] == [0.2, 0.4, 0.8, 1.0, 1.0]
    client.close()
    outbox.close()
