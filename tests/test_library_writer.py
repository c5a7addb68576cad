"""The group-commit WriteQueue: units share a transaction but fail alone; cancelled units never run."""

from __future__ import annotations

import asyncio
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
    session.add(AuditEntry(actor="test", action="doomed-unflushed", target="t"))  # pending when it fails
    raise ValueError("this unit fails")


def test_units_in_one_batch_fail_alone_and_commit_together(db: Database) -> None:
    recorder = Recorder()
    writer = WriteQueue(db, recorder)

    async def scenario() -> list[Any]:
        # Queued in one loop iteration, before the first transaction starts: one batch.
        return await asyncio.gather(
            writer.run(audit("a")), writer.run(failing), writer.run(audit("b")), return_exceptions=True
        )

    first, doomed, last = asyncio.run(scenario())
    assert (first, last) == ("a", "b")
    assert isinstance(doomed, ValueError) and "this unit fails" in str(doomed)
    with db.read() as session:
        actions = list(session.scalars(select(AuditEntry.action).order_by(AuditEntry.id)))
    assert actions == ["a", "b"]
    assert [e["action"] for e in recorder.events] == ["a", "b"]
    assert writer.batches == 1 and writer.units == 3
    writer.close()


def test_a_cancelled_unit_never_runs(db: Database) -> None:
    writer = WriteQueue(db, Recorder())

    async def scenario() -> str:
        cancelled = asyncio.ensure_future(writer.run(audit("never")))
        after = asyncio.ensure_future(writer.run(audit("after")))
        await asyncio.sleep(0)  # both units are queued; the transaction is being started
        cancelled.cancel()
        return await after

    assert asyncio.run(scenario()) == "after"
    with db.read() as session:
        assert session.scalar(select(func.count()).select_from(AuditEntry).where(AuditEntry.action == "never")) == 0
        assert session.scalar(select(func.count()).select_from(AuditEntry).where(AuditEntry.action == "after")) == 1
    writer.close()


def test_a_batch_takes_at_most_max_batch_units(db: Database) -> None:
    writer = WriteQueue(db, Recorder(), max_batch=4)

    async def scenario() -> list[str]:
        return await asyncio.gather(*(writer.run(audit(f"u{i}")) for i in range(9)))

    assert asyncio.run(scenario()) == [f"u{i}" for i in range(9)]
    assert (writer.batches, writer.units) == (3, 9)
    writer.close()
