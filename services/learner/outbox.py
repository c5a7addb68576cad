"""The learner's durable outbox: nothing learned is lost while the library is down (DESIGN §7).

Each learned demonstration becomes one **job** in a SQLite file in the data folder
(``learner_outbox.db``, WAL, synchronous=FULL) *before* anything is sent. A job has up to three
steps, each an idempotent POST whose ``Idempotency-Key`` is derived from the job id:

1. ``POST /v1/demonstrations`` (the provenance), remembering the id it returns;
2. ``POST /v1/primitives`` (only for a new primitive);
3. ``POST /v1/primitives/{name}/versions`` naming the demonstration.

Progress is written after every step, so a restart resumes where it stopped, and a step that
reached the library but whose answer was lost is replayed by the library (same key, same
answer): the version is stored exactly once. Jobs are delivered in the order they were
learned (a version of a new primitive waits for its creation). A 4xx answer rejects the job
(kept, with the reason, for inspection); anything else is retried with exponential backoff.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from services.library.client import LibraryClient, LibraryRejected, LibraryUnavailable

SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    job_id TEXT NOT NULL UNIQUE,
    primitive TEXT NOT NULL,
    primitive_body TEXT,
    demonstration_body TEXT NOT NULL,
    version_body TEXT NOT NULL,
    meta TEXT NOT NULL,
    state TEXT NOT NULL DEFAULT 'pending' CHECK (state IN ('pending', 'done', 'rejected')),
    demonstration_ref INTEGER,
    primitive_done INTEGER NOT NULL DEFAULT 0,
    version_number INTEGER,
    attempts INTEGER NOT NULL DEFAULT 0,
    last_error TEXT NOT NULL DEFAULT '',
    created_wall REAL NOT NULL,
    delivered_wall REAL
);
"""


@dataclass(frozen=True)
class Job:
    job_id: str
    primitive: str
    primitive_body: dict | None
    demonstration_body: dict
    version_body: dict
    meta: dict
    state: str = "pending"
    demonstration_ref: int | None = None
    primitive_done: bool = False
    version_number: int | None = None
    attempts: int = 0
    last_error: str = ""
    created_wall: float = 0.0
    delivered_wall: float | None = None

    @property
    def creates_primitive(self) -> bool:
        return self.primitive_body is not None


@dataclass(frozen=True)
class Delivery:
    """The outcome of one delivery attempt of a job."""

    job: Job
    ok: bool
    rejected: bool = False
    error: str = ""


class Outbox:
    """Jobs in a SQLite file; thread-safe (one connection behind a lock)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(str(self.path), check_same_thread=False, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")
        self._db.execute("PRAGMA busy_timeout=5000")
        self._db.executescript(SCHEMA)
        self._lock = threading.Lock()

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def add(self, primitive: str, primitive_body: dict | None, demonstration_body: dict,
            version_body: dict, meta: dict | None = None) -> Job:
        """Store a job durably and return it (nothing is sent here)."""
        job_id = uuid.uuid4().hex
        with self._lock:
            self._db.execute(
                "INSERT INTO jobs (job_id, primitive, primitive_body, demonstration_body, version_body, meta,"
                " created_wall) VALUES (?, ?, ?, ?, ?, ?, ?)",
                (job_id, primitive, None if primitive_body is None else json.dumps(primitive_body),
                 json.dumps(demonstration_body), json.dumps(version_body), json.dumps(meta or {}), time.time()))
        job = self.get(job_id)
        assert job is not None
        return job

    def get(self, job_id: str) -> Job | None:
        with self._lock:
            row = self._db.execute("SELECT * FROM jobs WHERE job_id = ?", (job_id,)).fetchone()
            names = [d[0] for d in self._db.execute("SELECT * FROM jobs LIMIT 0").description]
        return None if row is None else _job(dict(zip(names, row)))

    def jobs(self, state: str | None = None) -> list[Job]:
        with self._lock:
            cursor = self._db.execute(
                "SELECT * FROM jobs" + (" WHERE state = ?" if state else "") + " ORDER BY seq",
                (state,) if state else ())
            names = [d[0] for d in cursor.description]
            rows = cursor.fetchall()
        return [_job(dict(zip(names, r))) for r in rows]

    def pending(self) -> list[Job]:
        return self.jobs("pending")

    def _update(self, job_id: str, **values: Any) -> None:
        sets = ", ".join(f"{k} = ?" for k in values)
        with self._lock:
            self._db.execute(f"UPDATE jobs SET {sets} WHERE job_id = ?", (*values.values(), job_id))

    def deliver(self, job: Job, client: LibraryClient) -> Delivery:
        """Run the remaining steps of ``job``; never raises for library errors."""
        key = job.job_id
        self._update(key, attempts=job.attempts + 1)
        try:
            demo_ref = job.demonstration_ref
            if demo_ref is None:
                demo_ref = int(client.create_demonstration(job.demonstration_body, f"{key}-demonstration")["id"])
                self._update(key, demonstration_ref=demo_ref)
            if job.creates_primitive and not job.primitive_done:
                try:
                    client.create_primitive(job.primitive_body, f"{key}-primitive")
                except LibraryRejected as exc:
                    if exc.status != 409:
                        raise
                self._update(key, primitive_done=1)
            body = dict(job.version_body, demonstrations=[demo_ref])
            version = client.create_version(job.primitive, body, f"{key}-version")
            self._update(key, version_number=int(version["number"]), state="done",
                         delivered_wall=time.time(), last_error="")
        except LibraryRejected as exc:
            self._update(key, state="rejected", last_error=str(exc))
            return Delivery(self.get(key), ok=False, rejected=True, error=str(exc))
        except (LibraryUnavailable, KeyError, TypeError, ValueError) as exc:
            self._update(key, last_error=str(exc))
            return Delivery(self.get(key), ok=False, error=str(exc))
        return Delivery(self.get(key), ok=True)


class Backoff:
    """Exponential backoff between retries: ``initial_s`` doubling up to ``max_s``."""

    def __init__(self, initial_s: float = 0.2, max_s: float = 5.0):
        self.initial_s, self.max_s = initial_s, max_s
        self.delay_s = initial_s

    def failed(self) -> float:
        delay = self.delay_s
        self.delay_s = min(self.max_s, self.delay_s * 2)
        return delay

    def reset(self) -> None:
        self.delay_s = self.initial_s


def _job(row: dict) -> Job:
    return Job(job_id=row["job_id"], primitive=row["primitive"],
               primitive_body=None if row["primitive_body"] is None else json.loads(row["primitive_body"]),
               demonstration_body=json.loads(row["demonstration_body"]),
               version_body=json.loads(row["version_body"]), meta=json.loads(row["meta"]),
               state=row["state"], demonstration_ref=row["demonstration_ref"],
               primitive_done=bool(row["primitive_done"]), version_number=row["version_number"],
               attempts=row["attempts"], last_error=row["last_error"], created_wall=row["created_wall"],
               delivered_wall=row["delivered_wall"])
