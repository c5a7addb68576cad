"""Engines, sessions and migrations for SQLite (default) and PostgreSQL.

SQLite: WAL journal, ``synchronous=FULL`` (an acknowledged write survives a crash),
foreign keys on, a busy timeout, and ``BEGIN IMMEDIATE`` for write transactions so
writers queue for the lock instead of failing on upgrade. PostgreSQL: write
transactions take one transaction-scoped advisory lock first, which orders writes the
way SQLite's single writer does, so audit ids and keyset cursors follow commit order;
version numbering also locks the parent primitive row (``SELECT … FOR UPDATE``).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import Connection, Engine, create_engine, event, text
from sqlalchemy.orm import Session, sessionmaker

MIGRATIONS_DIR = Path(__file__).with_name("migrations")
SQLITE_BUSY_TIMEOUT_MS = 30_000
WRITE_LOCK_KEY = 0x6763_6C69  # "gcli": the advisory lock id of library writes on PostgreSQL


class NotMigratedError(RuntimeError):
    """The database schema is missing or older than this code's migrations."""


def sqlite_url(data_dir: Path) -> str:
    return f"sqlite:///{(data_dir / 'library.db').resolve()}"


def make_engine(url: str, pool_size: int = 8) -> Engine:
    """An engine for ``url`` with the durability and locking settings described above."""
    if url.startswith("sqlite"):
        engine = create_engine(
            url,
            pool_size=pool_size,
            max_overflow=2 * pool_size,
            connect_args={"check_same_thread": False, "timeout": SQLITE_BUSY_TIMEOUT_MS / 1000},
        )
        event.listen(engine, "connect", _sqlite_on_connect)
        event.listen(engine, "begin", _sqlite_on_begin)
        return engine
    return create_engine(url, pool_size=pool_size, max_overflow=2 * pool_size, pool_pre_ping=True)


def _sqlite_on_connect(dbapi_connection: Any, _record: Any) -> None:
    # Let SQLAlchemy's "begin" event issue BEGIN itself (pysqlite's own handling would defer it).
    dbapi_connection.isolation_level = None
    cursor = dbapi_connection.cursor()
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.execute("PRAGMA synchronous=FULL")
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
    cursor.close()


def _sqlite_on_begin(conn: Any) -> None:
    mode = "IMMEDIATE" if conn.get_execution_options().get("gc_write") else "DEFERRED"
    conn.exec_driver_sql(f"BEGIN {mode}")


class Database:
    """The engine plus session factories for read and write transactions."""

    def __init__(self, url: str, pool_size: int = 8) -> None:
        self.url = url
        self.engine = make_engine(url, pool_size)
        self.is_postgres = self.engine.dialect.name == "postgresql"
        self._reader = sessionmaker(self.engine, expire_on_commit=False)
        self._writer = sessionmaker(self.engine.execution_options(gc_write=True), expire_on_commit=False)

    @contextlib.contextmanager
    def read(self) -> Iterator[Session]:
        with self._reader() as session, session.begin():
            yield session

    @contextlib.contextmanager
    def connect(self) -> Iterator[Connection]:
        """A read-only Core connection (one consistent snapshot) for the hot read paths."""
        with self.engine.connect() as conn:
            yield conn

    @contextlib.contextmanager
    def write(self) -> Iterator[Session]:
        """A write transaction; it commits when the block ends without an exception."""
        with self._writer() as session, session.begin():
            self.lock_for_write(session)
            yield session

    def write_session(self) -> Session:
        """A session for write transactions driven by hand (``begin``, ``lock_for_write``, ``commit``)."""
        return self._writer()

    def lock_for_write(self, session: Session) -> None:
        """Start the write transaction: ``BEGIN IMMEDIATE`` on SQLite, the advisory lock on PostgreSQL.

        Either may wait for another process's write transaction (up to the busy timeout)."""
        session.connection()
        if self.is_postgres:
            session.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": WRITE_LOCK_KEY})

    def close(self) -> None:
        self.engine.dispose()

    # -- migrations --------------------------------------------------------------------
    def alembic_config(self) -> Config:
        config = Config()
        config.set_main_option("script_location", str(MIGRATIONS_DIR))
        config.attributes["engine"] = self.engine
        return config

    def head_revision(self) -> str | None:
        return ScriptDirectory.from_config(self.alembic_config()).get_current_head()

    def current_revision(self) -> str | None:
        with self.engine.connect() as conn:
            return MigrationContext.configure(conn).get_current_revision()

    def upgrade(self) -> None:
        """Apply every pending Alembic migration (``graspcycle library migrate``)."""
        command.upgrade(self.alembic_config(), "head")

    def check_migrated(self) -> None:
        """Raise NotMigratedError, with the command that fixes it, unless the schema is at head."""
        current, head = self.current_revision(), self.head_revision()
        if current != head:
            raise NotMigratedError(
                f"library database {self.engine.url.render_as_string(hide_password=True)} is at "
                f"migration {current or 'none'}, this code needs {head}. Migrate it with "
                "`graspcycle library migrate` (or `python -m services.library --migrate`, or set "
                "GC_LIBRARY_AUTO_MIGRATE=1)."
            )
