"""Group commit: one thread runs every write of this process, many per transaction.

With ``synchronous=FULL`` each SQLite commit costs an fsync (milliseconds), which would cap
one process at a few hundred commits a second. Requests hand their unit of work to the
WriteQueue; its thread takes whatever is queued (up to ``max_batch``), runs each unit in
its own SAVEPOINT inside one write transaction, commits once, and only then answers the
requests: a unit that fails rolls back alone, and nothing is acknowledged before it is
durable. Writes from other processes still serialise on the database lock.
"""

from __future__ import annotations

import asyncio
import logging
import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any, TypeVar

from sqlalchemy.orm import Session

from services.library.db import Database
from services.library.events import EventSink

T = TypeVar("T")
log = logging.getLogger("graspcycle.library")
Unit = Callable[[Session], tuple[Any, list[dict[str, Any]]]]
"""A write: returns its result and the audit entries (``store.audit_out``) to publish."""


class WriteQueue:
    def __init__(self, db: Database, events: EventSink, max_batch: int = 64) -> None:
        self.db, self.events, self.max_batch = db, events, max_batch
        self.batches = 0
        self.units = 0
        self._queue: queue.SimpleQueue[tuple[Unit, Future[Any]] | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="library-writer", daemon=True)
        self._thread.start()

    def submit(self, unit: Unit) -> Future[Any]:
        """Queue ``unit``; the future gets its result once committed (or its error)."""
        future: Future[Any] = Future()
        self._queue.put((unit, future))
        return future

    async def run(self, unit: Unit) -> Any:
        """Run ``unit`` in a write transaction and wait, without a thread, for the commit."""
        return await asyncio.wrap_future(self.submit(unit))

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join(10)

    def _run(self) -> None:
        while (item := self._queue.get()) is not None:
            batch = [item]
            while len(batch) < self.max_batch:
                try:
                    nxt = self._queue.get_nowait()
                except queue.Empty:
                    break
                if nxt is None:
                    self._queue.put(None)
                    break
                batch.append(nxt)
            self._commit(batch)

    def _commit(self, batch: list[tuple[Unit, Future[Any]]]) -> None:
        outcomes: list[tuple[Future[Any], bool, Any]] = []
        events: list[dict[str, Any]] = []
        try:
            with self.db.write() as session:
                for unit, future in batch:
                    if not future.set_running_or_notify_cancel():
                        continue  # its request went away before the unit started: nothing to do
                    session.expire_all()  # each unit reads fresh rows, whatever earlier units wrote
                    try:
                        with session.begin_nested():
                            result, unit_events = unit(session)
                    except Exception as exc:  # noqa: BLE001 - the unit's own error goes back to its caller
                        outcomes.append((future, False, exc))
                    else:
                        outcomes.append((future, True, result))
                        events += unit_events
        except BaseException as exc:  # noqa: BLE001 - the commit failed: nothing of the batch is stored
            log.exception("write batch of %d failed to commit", len(batch))
            own_errors = {id(future): value for future, ok, value in outcomes if not ok}
            for _unit, future in batch:
                if not future.done():  # cancelled ones are done already
                    future.set_exception(own_errors.get(id(future), exc))
            return
        self.batches += 1
        self.units += len(batch)
        for future, ok, value in outcomes:
            if ok:
                future.set_result(value)
            else:
                future.set_exception(value)
        if events:
            try:
                self.events.publish(events)
            except Exception:  # noqa: BLE001 - a lost event is recovered from /v1/events
                log.exception("publishing %d library events failed", len(events))
