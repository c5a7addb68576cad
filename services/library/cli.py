"""``graspcycle library …``: migrate the database and manage API tokens, without a server.

Every command works directly on the database named by ``--database-url`` /
``GC_LIBRARY_DATABASE_URL`` (default: SQLite ``library.db`` in ``--data-dir`` / ``GC_DATA_DIR``).
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Annotated

import typer
from sqlalchemy import select
from sqlalchemy.exc import IntegrityError

from services.library.auth import SCOPES, create_token, highest_scope, revoke_token
from services.library.db import Database, NotMigratedError
from services.library.models import ApiToken, utc_now
from services.library.settings import LibrarySettings

app = typer.Typer(help="The primitive library: database migrations and API tokens.", no_args_is_help=True)
token_app = typer.Typer(help="Create, list and revoke library API tokens.", no_args_is_help=True)
app.add_typer(token_app, name="token")

DataDir = Annotated[Path, typer.Option("--data-dir", envvar="GC_DATA_DIR", help="data folder")]
DatabaseUrl = Annotated[
    str | None, typer.Option("--database-url", envvar="GC_LIBRARY_DATABASE_URL", help="SQLAlchemy URL")
]


def _database(data_dir: Path, database_url: str | None, *, migrated: bool = True) -> Database:
    db = Database(LibrarySettings(data_dir=data_dir, database_url=database_url).resolved_database_url(), pool_size=1)
    if migrated:
        try:
            db.check_migrated()
        except NotMigratedError as exc:
            typer.echo(str(exc), err=True)
            raise typer.Exit(2) from None
    return db


@app.command()
def migrate(data_dir: DataDir = Path("data"), database_url: DatabaseUrl = None) -> None:
    """Apply every pending migration (safe to repeat)."""
    db = _database(data_dir, database_url, migrated=False)
    db.upgrade()
    typer.echo(f"library database at migration {db.current_revision()}")


@token_app.command("create")
def token_create(
    name: Annotated[str, typer.Argument(help="unique token name, shown as the actor in the audit log")],
    scope: Annotated[
        list[str] | None, typer.Option("--scope", "-s", help=f"one of {', '.join(SCOPES)} (repeatable; default read)")
    ] = None,
    expires_in_days: Annotated[float | None, typer.Option(help="expiry, in days from now")] = None,
    data_dir: DataDir = Path("data"),
    database_url: DatabaseUrl = None,
) -> None:
    """Create a token and print it once (only its hash is stored)."""
    scope = scope or ["read"]
    try:
        highest_scope(scope)
    except ValueError as exc:
        typer.echo(str(exc), err=True)
        raise typer.Exit(2) from None
    expires = utc_now() + dt.timedelta(days=expires_in_days) if expires_in_days else None
    db = _database(data_dir, database_url)
    try:
        with db.write() as session:
            _row, token = create_token(session, name, scope, expires)
    except IntegrityError:
        typer.echo(f"a token named {name!r} exists", err=True)
        raise typer.Exit(1) from None
    typer.echo(token)


@token_app.command("list")
def token_list(data_dir: DataDir = Path("data"), database_url: DatabaseUrl = None) -> None:
    """List tokens: name, prefix, scopes, state (never the secret)."""
    db = _database(data_dir, database_url)
    with db.read() as session:
        rows = list(session.scalars(select(ApiToken).order_by(ApiToken.id)))
    now = utc_now()
    typer.echo(f"{'name':24} {'prefix':14} {'scopes':18} {'created':20} state")
    for row in rows:
        if row.revoked_at is not None:
            state = f"revoked {row.revoked_at:%Y-%m-%d %H:%M}"
        elif row.expires_at is not None and row.expires_at <= now:
            state = "expired"
        elif row.expires_at is not None:
            state = f"expires {row.expires_at:%Y-%m-%d %H:%M}"
        else:
            state = "active"
        typer.echo(f"{row.name:24} {row.prefix:14} {row.scopes:18} {row.created_at:%Y-%m-%d %H:%M:%S}  {state}")


@token_app.command("revoke")
def token_revoke(name: str, data_dir: DataDir = Path("data"), database_url: DatabaseUrl = None) -> None:
    """Revoke a token (servers stop accepting it within two seconds)."""
    db = _database(data_dir, database_url)
    with db.write() as session:
        revoked = revoke_token(session, name)
    if not revoked:
        typer.echo(f"no active token named {name!r}", err=True)
        raise typer.Exit(1)
    typer.echo(f"revoked {name}")


if __name__ == "__main__":
    app()
