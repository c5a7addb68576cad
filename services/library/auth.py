"""Scoped bearer tokens: ``gc_<prefix>_<secret>``, stored as prefix + SHA-256 of the secret.

Scopes are ordered: ``admin`` includes ``write``, which includes ``read``. The prefix finds
the row; the secret's hash is compared in constant time (``hmac.compare_digest``).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import hashlib
import hmac
import re
import secrets
from dataclasses import dataclass

from sqlalchemy import bindparam, or_, select
from sqlalchemy.orm import Session
from starlette.requests import HTTPConnection

from services.library.db import Database
from services.library.models import ApiToken, AuditEntry, UTCDateTime, utc_now
from services.library.prepared import Prepared, PreparedSet
from services.library.problems import ProblemError

SCOPES = ("read", "write", "admin")
TOKEN_PATTERN = re.compile(r"^gc_([a-z0-9]{4,32})_([A-Za-z0-9_-]{16,128})$")
REALM = 'Bearer realm="graspcycle-library"'


class TokenFormatError(ValueError):
    pass


@dataclass(frozen=True)
class Principal:
    """The caller a valid token stands for."""

    token_id: int
    name: str
    scope: str

    def allows(self, needed: str) -> bool:
        return SCOPES.index(self.scope) >= SCOPES.index(needed)


def secret_digest(secret: str) -> str:
    return hashlib.sha256(secret.encode()).hexdigest()


def split_token(token: str) -> tuple[str, str]:
    match = TOKEN_PATTERN.match(token)
    if match is None:
        raise TokenFormatError("a library token looks like gc_<prefix>_<secret>")
    return match.group(1), match.group(2)


def highest_scope(scopes: list[str]) -> str:
    unknown = set(scopes) - set(SCOPES)
    if unknown or not scopes:
        raise ValueError(f"scopes must be some of {', '.join(SCOPES)}; got {', '.join(scopes) or 'none'}")
    return max(scopes, key=SCOPES.index)


def create_token(
    session: Session,
    name: str,
    scopes: list[str],
    expires_at: dt.datetime | None = None,
    token: str | None = None,
    actor: str = "cli",
) -> tuple[ApiToken, str]:
    """Store a new token and return it with its full secret (shown once, never stored)."""
    if token is None:
        token = f"gc_{secrets.token_hex(6)}_{secrets.token_urlsafe(32)}"
    prefix, secret = split_token(token)
    row = ApiToken(
        name=name,
        prefix=prefix,
        secret_sha256=secret_digest(secret),
        scopes=" ".join(s for s in SCOPES if s in scopes),
        expires_at=expires_at,
    )
    highest_scope(scopes)
    session.add(row)
    session.add(AuditEntry(actor=actor, action="token.created", target=f"token:{name}", after_sha256=None))
    session.flush()
    return row, token


def ensure_token(session: Session, name: str, token: str, scopes: list[str]) -> ApiToken:
    """Make ``token`` valid under ``name`` (the bootstrap token of GC_LIBRARY_BOOTSTRAP_TOKEN)."""
    prefix, secret = split_token(token)
    row = session.scalar(select(ApiToken).where(ApiToken.name == name))
    wanted = " ".join(s for s in SCOPES if s in scopes)
    if row is None:
        return create_token(session, name, scopes, token=token, actor="bootstrap")[0]
    if (row.prefix, row.secret_sha256, row.scopes, row.revoked_at) != (prefix, secret_digest(secret), wanted, None):
        row.prefix, row.secret_sha256, row.scopes = prefix, secret_digest(secret), wanted
        row.revoked_at, row.expires_at = None, None
        session.add(AuditEntry(actor="bootstrap", action="token.rotated", target=f"token:{name}"))
    return row


def revoke_token(session: Session, name: str, actor: str = "cli") -> bool:
    row = session.scalar(select(ApiToken).where(ApiToken.name == name))
    if row is None or row.revoked_at is not None:
        return False
    row.revoked_at = utc_now()
    session.add(AuditEntry(actor=actor, action="token.revoked", target=f"token:{name}"))
    return True


_T = ApiToken.__table__
_SELECT_VALID_TOKEN = select(_T.c.id, _T.c.name, _T.c.scopes, _T.c.secret_sha256).where(
    _T.c.prefix == bindparam("b_prefix"),
    _T.c.revoked_at.is_(None),
    or_(_T.c.expires_at.is_(None), _T.c.expires_at > bindparam("b_now", type_=UTCDateTime())),
)
_TOKEN_SQL = PreparedSet(lambda dialect: {"select_valid": Prepared(_SELECT_VALID_TOKEN, dialect)})


class TokenVerifier:
    """Checks every bearer token against the database: revocation and expiry apply to the next request.

    There is no cache: a revoked token (``graspcycle library token revoke``, which may run in
    another process) is refused from the request after the revoking commit. The check is one
    indexed row read on a prepared statement (tens of microseconds).
    """

    def verify(self, db: Database, token: str) -> Principal | None:
        try:
            prefix, secret = split_token(token)
        except TokenFormatError:
            return None
        statement = _TOKEN_SQL.for_dialect(db.engine.dialect)["select_valid"]
        # A pooled DBAPI connection; the pool rolls it back on return, which ends the read on PostgreSQL.
        with contextlib.closing(db.engine.raw_connection()) as pooled:
            row = statement.one_or_none(pooled.dbapi_connection, {"b_prefix": prefix, "b_now": utc_now()})
        if row is None:
            return None
        token_id, name, scopes, digest = row
        if not hmac.compare_digest(digest, secret_digest(secret)):
            return None
        return Principal(token_id, name, highest_scope(scopes.split()))


def authenticate(request: HTTPConnection, scope: str) -> Principal:
    """The caller of ``request`` if its bearer token is valid and has ``scope``; else 401 or 403."""
    principal = request.scope.get("gc.principal")
    if principal is None:
        scheme, _, token = request.headers.get("authorization", "").partition(" ")
        if scheme.lower() != "bearer" or not token.strip():
            raise ProblemError(
                401,
                "Unauthorized",
                "Send Authorization: Bearer <token>.",
                kind="unauthenticated",
                headers={"WWW-Authenticate": REALM},
            )
        state = request.app.state
        principal = state.verifier.verify(state.db, token.strip())
        if principal is None:
            raise ProblemError(
                401,
                "Unauthorized",
                "The token is unknown, expired or revoked.",
                kind="unauthenticated",
                headers={"WWW-Authenticate": f'{REALM}, error="invalid_token"'},
            )
        request.scope["gc.principal"] = principal
    if not principal.allows(scope):
        raise ProblemError(
            403,
            "Forbidden",
            f"This needs a token with the {scope!r} scope.",
            kind="insufficient-scope",
            headers={"WWW-Authenticate": f'{REALM}, error="insufficient_scope", scope="{scope}"'},
        )
    return principal
