"""Group commit on the event loop: many requests per write transaction, one fsync for them all.

With ``synchronous=FULL`` each SQLite commit costs an fsync (milliseconds), which would cap
one process at a few hundred commits a second. Requests hand their unit of work to the
WriteQueue, which takes whatever is queued (up to ``max_batch``), runs each unit in its own
SAVEPOINT inside one write transaction, commits once, and only then answers the requests: a
unit that fails rolls back alone, and nothing is acknowledged before it is durable. Writes
from other processes still serialise on the database lock.

The units run on the event loop itself; only the two steps that wait (``BEGIN IMMEDIATE``
or the advisory lock, which may wait for another process, and the commit's fsync) run on a
single commit thread. A writer thread running the units would need the GIL back after every
SQLite call, from a loop busy parsing the next requests: each hand-over can wait for the
interpreter's switch interval (5 ms), and a batch of eight versions took four times as long
as with an idle loop. While a commit waits, the loop keeps accepting requests, which queue
for the next batch. On PostgreSQL the units' statements are round trips that hold the loop
(tens of microseconds each on a local server).
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from sqlalchemy.orm import Session

from services.library.db import Database
from services.library.events import EventSink

log = logging.getLogger("graspcycle.library")
Unit = Callable[[Session], tuple[Any, list[dict[str, Any]]]]
"""A write: returns its result (plain data, no ORM objects) and the audit entries (``store.audit_out``) to publish."""
SAVEPOINT = "gc_unit"
"""Each unit runs in this SAVEPOINT, issued on the DBAPI cursor: through the ORM's ``begin_nested``
a savepoint costs as much CPU as the version's own statements. Every unit ends with a flush, so
rolling back to the savepoint and emptying the session drops exactly what the failed unit did."""


class WriteQueue:
    def __init__(self, db: Database, events: EventSink, max_batch: int = 64) -> None:
        self.db, self.events, self.max_batch = db, events, max_batch
        self.batches = 0
        self.units = 0
        self._pending: list[tuple[Unit, asyncio.Future[Any]]] = []
        self._flusher: asyncio.Task[None] | None = None
        self._commit_thread = ThreadPoolExecutor(1, thread_name_prefix="library-commit")

    async def run(self, unit: Unit) -> Any:
        """Run ``unit`` in a write transaction; returns its result once committed (or raises its error).

        A request cancelled before its unit started never runs it; one cancelled later still commits.
        """
        loop = asyncio.get_running_loop()
        future: asyncio.Future[Any] = loop.create_future()
        self._pending.append((unit, future))
        if self._flusher is None or self._flusher.done() or self._flusher.get_loop() is not loop:
            self._flusher = loop.create_task(self._flush())
        return await future

    def close(self) -> None:
        """Wait for a commit in progress; later ``run`` calls fail."""
        self._commit_thread.shutdown(wait=True)

    async def _flush(self) -> None:
        while self._pending:
            await self._commit_batch()

    async def _commit_batch(self) -> None:
        loop = asyncio.get_running_loop()
        session = self.db.write_session()
        try:
            try:
                await loop.run_in_executor(self._commit_thread, self.db.lock_for_write, session)
            except BaseException as exc:  # noqa: BLE001 - no transaction: fail what is queued now
                batch, self._pending = self._pending[: self.max_batch], self._pending[self.max_batch :]
                log.exception("could not start a write transaction for %d requests", len(batch))
                for _unit, future in batch:
                    if not future.done():
                        future.set_exception(exc)
                if not isinstance(exc, Exception):
                    raise
                return
            # Units that arrived while the lock was being taken join this batch.
            batch, self._pending = self._pending[: self.max_batch], self._pending[self.max_batch :]
            outcomes: list[tuple[asyncio.Future[Any], bool, Any]] = []
            try:
                events = self._run_units(session, batch, outcomes)
                await loop.run_in_executor(self._commit_thread, session.commit)
            except BaseException as exc:  # noqa: BLE001 - the transaction failed: nothing of the batch is stored
                log.exception("write batch of %d failed to commit", len(batch))
                own_errors = {id(future): value for future, ok, value in outcomes if not ok}
                for _unit, future in batch:
                    if not future.done():
                        future.set_exception(own_errors.get(id(future), exc))
                if not isinstance(exc, Exception):
                    raise
                return
        finally:
            session.close()
        self.batches += 1
        self.units += len(outcomes)
        for future, ok, value in outcomes:
            if future.done():  # its request went away while the unit committed
                continue
            if ok:
                future.set_result(value)
            else:
                future.set_exception(value)
        if events:
            try:
                self.events.publish(events)
            except Exception:  # noqa: BLE001 - a lost event is recovered from /v1/events
                log.exception("publishing %d library events failed", len(events))

    @staticmethod
    def _run_units(
        session: Session,
        batch: list[tuple[Unit, asyncio.Future[Any]]],
        outcomes: list[tuple[asyncio.Future[Any], bool, Any]],
    ) -> list[dict[str, Any]]:
        """Run each unit in its savepoint, appending (future, ok, result or error) to ``outcomes``;
        returns the audit entries of the units that succeeded."""
        events: list[dict[str, Any]] = []
        cursor = session.connection().connection.dbapi_connection.cursor()  # type: ignore[union-attr]
        for unit, future in batch:
            if future.done():
                continue  # its request went away before the unit started: nothing to do
            session.expire_all()  # each unit reads fresh rows, whatever earlier units wrote
            cursor.execute(f"SAVEPOINT {SAVEPOINT}")
            try:
                result, unit_events = unit(session)
                session.flush()
            except Exception as exc:  # noqa: BLE001 - the unit's own error goes back to its caller
                cursor.execute(f"ROLLBACK TO SAVEPOINT {SAVEPOINT}")
                session.expunge_all()  # whatever the failed unit left in the session goes too
                outcomes.append((future, False, exc))
            else:
                outcomes.append((future, True, result))
                events += unit_events
            cursor.execute(f"RELEASE SAVEPOINT {SAVEPOINT}")
        cursor.close()
        return events
