"""Library settings: command-line flags over ``GC_*`` environment variables over defaults."""

from __future__ import annotations

import argparse
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from services.library.db import sqlite_url

DEFAULT_PORT = 8470


@dataclass(frozen=True)
class LibrarySettings:
    data_dir: Path = Path("data")
    database_url: str | None = None
    """None: SQLite file ``library.db`` in ``data_dir``."""
    host: str = "127.0.0.1"
    port: int = DEFAULT_PORT
    bootstrap_token: str | None = None
    auto_migrate: bool = False
    cors_origins: tuple[str, ...] = ()
    max_body_bytes: int = 1 << 20
    workers: int = 1
    zenoh_endpoints: tuple[str, ...] = field(default=())

    def resolved_database_url(self) -> str:
        if self.database_url:
            return self.database_url
        self.data_dir.mkdir(parents=True, exist_ok=True)
        return sqlite_url(self.data_dir)


def _bool(text: str) -> bool:
    return text.strip().lower() in {"1", "true", "yes", "on"}


def _list(text: str) -> tuple[str, ...]:
    return tuple(part.strip() for part in text.split(",") if part.strip())


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data-dir", help="data folder (GC_DATA_DIR, default ./data)")
    parser.add_argument("--database-url", help="SQLAlchemy URL (GC_LIBRARY_DATABASE_URL; default SQLite in the data folder)")
    parser.add_argument("--host", help="bind address (GC_LIBRARY_HOST, default 127.0.0.1)")
    parser.add_argument("--port", type=int, help=f"TCP port (GC_LIBRARY_PORT, default {DEFAULT_PORT})")
    parser.add_argument("--migrate", action="store_true", default=None, help="apply pending migrations at start (GC_LIBRARY_AUTO_MIGRATE=1)")
    parser.add_argument("--cors-origin", action="append", help="allow CORS from this origin (GC_LIBRARY_CORS_ORIGINS, comma separated)")
    parser.add_argument("--max-body-bytes", type=int, help="request body cap (GC_LIBRARY_MAX_BODY_BYTES, default 1 MiB)")
    parser.add_argument("--workers", type=int, help="uvicorn worker processes (GC_LIBRARY_WORKERS, default 1)")
    parser.add_argument("--zenoh-endpoint", action="append", help="zenoh router endpoint (GC_ZENOH_ENDPOINTS, comma separated)")


def from_args(args: argparse.Namespace | None = None, env: Mapping[str, str] | None = None) -> LibrarySettings:
    env = os.environ if env is None else env
    ns = vars(args) if args is not None else {}

    def pick(flag: str, var: str, default: str | None = None) -> str | None:
        value = ns.get(flag)
        return str(value) if value is not None else env.get(var, default)

    cors = ns.get("cors_origin") or _list(env.get("GC_LIBRARY_CORS_ORIGINS", ""))
    zenoh = ns.get("zenoh_endpoint") or _list(env.get("GC_ZENOH_ENDPOINTS", ""))
    return LibrarySettings(
        data_dir=Path(pick("data_dir", "GC_DATA_DIR", "data") or "data"),
        database_url=pick("database_url", "GC_LIBRARY_DATABASE_URL") or None,
        host=pick("host", "GC_LIBRARY_HOST", "127.0.0.1") or "127.0.0.1",
        port=int(pick("port", "GC_LIBRARY_PORT", str(DEFAULT_PORT)) or DEFAULT_PORT),
        bootstrap_token=env.get("GC_LIBRARY_BOOTSTRAP_TOKEN") or None,
        auto_migrate=bool(ns.get("migrate")) or _bool(env.get("GC_LIBRARY_AUTO_MIGRATE", "0")),
        cors_origins=tuple(cors),
        max_body_bytes=int(pick("max_body_bytes", "GC_LIBRARY_MAX_BODY_BYTES", str(1 << 20)) or (1 << 20)),
        workers=int(pick("workers", "GC_LIBRARY_WORKERS", "1") or 1),
        zenoh_endpoints=tuple(zenoh),
    )
