"""Library settings: command-line flags over ``GC_*`` environment variables over defaults.

The common flags (``--data-dir``/``GC_DATA_DIR``, ``--router``/``GC_ROUTER``, logging) come
from ``services.base``; these are the library's own.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass
from pathlib import Path

from services.base import ServiceConfig
from services.library.db import sqlite_url

DEFAULT_PORT = 8000


@dataclass(frozen=True)
class LibrarySettings:
    data_dir: Path = Path("data")
    database_url: str | None = None
    """None: SQLite file ``library.db`` in ``data_dir``."""
    host: str = "127.0.0.1"
    port: int = DEFAULT_PORT
    bootstrap_token: str | None = None
    """A token (``gc_<prefix>_<secret>``) made valid with the admin scope at start."""
    auto_migrate: bool = False
    cors_origins: tuple[str, ...] = ()
    max_body_bytes: int = 1 << 20

    def resolved_database_url(self) -> str:
        if self.database_url:
            return self.database_url
        self.data_dir.mkdir(parents=True, exist_ok=True)
        return sqlite_url(self.data_dir)


def _env(name: str, default: str = "") -> str:
    return os.environ.get(f"GC_LIBRARY_{name}", default)


def _list(text: str) -> tuple[str, ...]:
    return tuple(part.strip() for part in text.split(",") if part.strip())


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--database-url",
        default=_env("DATABASE_URL"),
        help="SQLAlchemy URL, e.g. postgresql+psycopg://user@host/db (default: SQLite library.db "
        "in the data folder) [GC_LIBRARY_DATABASE_URL]",
    )
    parser.add_argument("--host", default=_env("HOST", "127.0.0.1"), help="bind address [GC_LIBRARY_HOST]")
    parser.add_argument(
        "--port", type=int, default=int(_env("PORT", str(DEFAULT_PORT))), help="TCP port [GC_LIBRARY_PORT]"
    )
    parser.add_argument(
        "--migrate",
        action="store_true",
        default=_env("AUTO_MIGRATE", "0").lower() in {"1", "true", "yes"},
        help="apply pending migrations at start [GC_LIBRARY_AUTO_MIGRATE=1]",
    )
    parser.add_argument(
        "--cors-origin",
        default=_env("CORS_ORIGINS"),
        help="origins allowed by CORS, comma separated (default: no CORS) [GC_LIBRARY_CORS_ORIGINS]",
    )
    parser.add_argument(
        "--max-body-bytes",
        type=int,
        default=int(_env("MAX_BODY_BYTES", str(1 << 20))),
        help="request body cap [GC_LIBRARY_MAX_BODY_BYTES]",
    )


def from_config(config: ServiceConfig) -> LibrarySettings:
    """Settings from the parsed service config; the bootstrap token only from the environment."""
    extra = config.extra
    return LibrarySettings(
        data_dir=config.data_dir,
        database_url=extra.database_url or None,
        host=extra.host,
        port=extra.port,
        bootstrap_token=_env("BOOTSTRAP_TOKEN") or None,
        auto_migrate=extra.migrate,
        cors_origins=_list(extra.cors_origin),
        max_body_bytes=extra.max_body_bytes,
    )
