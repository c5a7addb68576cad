"""Throwaway libraries for tests and benchmarks: a fresh PostgreSQL database, a real server.

``fresh_postgres()`` creates ``gc_test_<random>`` on the server of ``GC_TEST_POSTGRES_URL``
(default ``postgresql+psycopg://postgres@127.0.0.1:5432/test``) and drops it afterwards.
``LibraryServer`` runs ``python -m services.library`` as a child process on a free port,
connected to a zenoh router (its own in-process ``proto.bus.Router`` unless given one).
"""

from __future__ import annotations

import contextlib
import os
import secrets
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url

from proto import bus
from services.library.db import sqlite_url

ADMIN_URL_DEFAULT = "postgresql+psycopg://postgres@127.0.0.1:5432/test"
REPO_ROOT = Path(__file__).resolve().parents[2]


class PostgresUnavailable(RuntimeError):
    pass


@contextlib.contextmanager
def database_for_test(backend: str, tmp_dir: Path) -> Iterator[str]:
    """A fresh database URL for a pytest fixture: ``sqlite`` in ``tmp_dir`` or ``postgres``.

    Without a PostgreSQL server the test is skipped, except under CI (``CI`` set), where it fails.
    """
    import pytest

    if backend == "sqlite":
        yield sqlite_url(tmp_dir)
        return
    try:
        with fresh_postgres() as url:
            yield url
    except PostgresUnavailable as exc:
        if os.environ.get("CI"):
            pytest.fail(f"CI needs PostgreSQL on 127.0.0.1:5432 (.ci/postgres.sh starts it): {exc}")
        pytest.skip(str(exc))


@contextlib.contextmanager
def fresh_postgres() -> Iterator[str]:
    """Yield the URL of a new, empty PostgreSQL database; drop it on exit."""
    admin_url = make_url(os.environ.get("GC_TEST_POSTGRES_URL", ADMIN_URL_DEFAULT))
    admin = create_engine(admin_url, isolation_level="AUTOCOMMIT", connect_args={"connect_timeout": 3})
    name = f"gc_test_{secrets.token_hex(6)}"
    try:
        with admin.connect() as conn:
            conn.execute(text(f'CREATE DATABASE "{name}"'))
    except Exception as exc:  # noqa: BLE001 - any connection failure means "no server"
        admin.dispose()
        raise PostgresUnavailable(f"no PostgreSQL at {admin_url.render_as_string(hide_password=True)}: {exc}") from exc
    try:
        yield admin_url.set(database=name).render_as_string(hide_password=False)
    finally:
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def new_token() -> str:
    return f"gc_{secrets.token_hex(6)}_{secrets.token_urlsafe(32)}"


class LibraryServer:
    """``python -m services.library`` in a child process, with an admin bootstrap token."""

    def __init__(
        self,
        data_dir: Path,
        database_url: str | None = None,
        extra_env: dict[str, str] | None = None,
        token: str | None = None,
        router: str | None = None,
        log_path: Path | None = None,
    ) -> None:
        self.router_endpoint = router or f"tcp/127.0.0.1:{free_port()}"
        self._router = None if router else bus.Router([self.router_endpoint])
        self.data_dir = data_dir
        self.database_url = database_url
        self.token = token or new_token()
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.extra_env = extra_env or {}
        self.log_path = log_path
        """The child's stderr goes here when given (else it is inherited)."""
        self.process: subprocess.Popen[bytes] | None = None

    @property
    def headers(self) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.token}"}

    def start(self, timeout_s: float = 60.0) -> None:
        """Launch the server and wait until it is ready."""
        self.launch()
        self.wait_ready(timeout_s)

    def launch(self) -> None:
        """Start the child process (and the owned router) without waiting for it."""
        if self._router is not None and self._router.session is None:
            self._router.start()
        env = (
            dict(os.environ)
            | self.extra_env
            | {
                "GC_ROUTER": self.router_endpoint,
                "GC_DATA_DIR": str(self.data_dir),
                "GC_LIBRARY_BOOTSTRAP_TOKEN": self.token,
                "GC_LIBRARY_AUTO_MIGRATE": "1",
                "GC_LIBRARY_PORT": str(self.port),
            }
        )
        if self.database_url:
            env["GC_LIBRARY_DATABASE_URL"] = self.database_url
        stderr = self.log_path.open("ab") if self.log_path else None
        try:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "services.library"], cwd=REPO_ROOT, env=env, stderr=stderr
            )
        finally:
            if stderr is not None:
                stderr.close()

    def wait_ready(self, timeout_s: float = 60.0) -> None:
        """Poll /readyz until it answers 200; RuntimeError if the child dies or time runs out."""
        assert self.process is not None, "launch() first"
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"library server exited with {self.process.returncode}")
            with contextlib.suppress(httpx.HTTPError):
                if httpx.get(f"{self.url}/readyz", timeout=1.0).status_code == 200:
                    return
            time.sleep(0.1)
        self.stop()
        raise RuntimeError("library server did not become ready")

    def kill(self) -> None:
        """SIGKILL: no shutdown handlers, no flush (the crash-safety test)."""
        if self.process is not None and self.process.poll() is None:
            self.process.send_signal(signal.SIGKILL)
            self.process.wait(10)

    def stop(self) -> None:
        """SIGTERM and wait; also stops the router this server owns."""
        if self.process is not None and self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(10)
            except subprocess.TimeoutExpired:
                self.kill()
        if self._router is not None:
            self._router.stop()

    def __enter__(self) -> LibraryServer:
        self.start()
        return self

    def __exit__(self, *_exc: object) -> None:
        self.stop()
