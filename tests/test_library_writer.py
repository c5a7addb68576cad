"""The group-commit WriteQueue: units share a transaction but fail alone; cancelled units never run."""

from __future__ import annotations

import threading
from concurrent.futures import Future
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from services.library.db import Database, sqlite_url
from services.library.models import AuditEntry
from services.library.writer import WriteQueue


class Recorder:
    def __init__(self) -> None:
        self.events: list[dict[str, Any]] = []

    def publish(self, entries: list[dict[str, Any]]) -> None:
        self.events.extend(entries)


@pytest.fixture
def db(tmp_path: Path) -> Database:
    database = Database(sqlite_url(tmp_path))
    database.upgrade()
    yield database
    database.close()


def audit(action: str) -> Any:
    def unit(session: Session) -> tuple[str, list[dict[str, Any]]]:
        entry = AuditEntry(actor="test", action=action, target="t")
        session.add(entry)
        session.flush()
        return action, [{"id": entry.id, "action": action}]

    return unit


def failing(session: Session) -> tuple[None, list[dict[str, Any]]]:
    session.add(AuditEntry(actor="test", action="doomed", target="t"))
    session.flush()
    raise ValueError("this unit fails")


def test_units_in_one_batch_fail_alone_and_commit_together(db: Database) -> None:
    recorder = Recorder()
    writer = WriteQueue(db, recorder)
    gate, started = threading.Event(), threading.Event()

    def blocker(session: Session) -> tuple[None, list[dict[str, Any]]]:
        started.set()
        gate.wait(5)
        return None, []

    first = writer.submit(blocker)  # holds the writer so the next three queue up into one batch
    assert started.wait(5)
    futures = [writer.submit(audit("a")), writer.submit(failing), writer.submit(audit("b"))]
    gate.set()
    first.result(5)
    assert futures[0].result(5) == "a" and futures[2].result(5) == "b"
    with pytest.raises(ValueError, match="this unit fails"):
        futures[1].result(5)
    with db.read() as session:
        actions = list(session.scalars(select(AuditEntry.action).order_by(AuditEntry.id)))
    assert actions == ["a", "b"]
    assert [e["action"] for e in recorder.events] == ["a", "b"]
    assert writer.batches == 2 and writer.units == 4
    writer.close()


def test_a_cancelled_unit_never_runs(db: Database) -> None:
    writer = WriteQueue(db, Recorder())
    gate = threading.Event()
    started = threading.Event()

    def blocker(session: Session) -> tuple[None, list[dict[str, Any]]]:
        started.set()
        gate.wait(5)
        return None, []

    held: Future[Any] = writer.submit(blocker)
    assert started.wait(5)
    cancelled = writer.submit(audit("never"))
    assert cancelled.cancel()
    gate.set()
    held.result(5)
    assert writer.submit(audit("after")).result(5) == "after"
    with db.read() as session:
        assert session.scalar(select(func.count()).select_from(AuditEntry).where(AuditEntry.action == "never")) == 0
    writer.close()
