"""Scoped bearer tokens: ``gc_<prefix>_<secret>``, stored as prefix + SHA-256 of the secret.

Scopes are ordered: ``admin`` includes ``write``, which includes ``read``. The prefix finds
the row; the secret's hash is compared in constant time (``hmac.compare_digest``).
"""

from __future__ import annotations

import datetime as dt
import hashlib
import hmac
import re
import secrets
import threading
import time
from dataclasses import dataclass

from sqlalchemy import select
from sqlalchemy.orm import Session
from starlette.requests import HTTPConnection

from services.library.models import ApiToken, AuditEntry, utc_now
from services.library.problems import ProblemError

SCOPES = ("read", "write", "admin")
TOKEN_PATTERN = re.compile(r"^gc_([a-z0-9]{4,32})_([A-Za-z0-9_-]{16,128})$")
REALM = 'Bearer realm="graspcycle-library"'
CACHE_SECONDS = 2.0
"""How long a verified token is trusted before the database is asked again (revocation delay)."""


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


class TokenVerifier:
    """Checks bearer tokens against the database, trusting a hit for CACHE_SECONDS."""

    def __init__(self) -> None:
        self._cache: dict[str, tuple[float, Principal]] = {}
        self._lock = threading.Lock()

    def verify(self, session_factory, token: str) -> Principal | None:  # noqa: ANN001
        digest = secret_digest(token)
        now = time.monotonic()
        with self._lock:
            hit = self._cache.get(digest)
        if hit is not None and now - hit[0] < CACHE_SECONDS:
            return hit[1]
        try:
            prefix, secret = split_token(token)
        except TokenFormatError:
            return None
        with session_factory() as session:
            row = session.scalar(select(ApiToken).where(ApiToken.prefix == prefix))
        if row is None or not hmac.compare_digest(row.secret_sha256, secret_digest(secret)):
            return None
        if row.revoked_at is not None or (row.expires_at is not None and row.expires_at <= utc_now()):
            return None
        principal = Principal(row.id, row.name, highest_scope(row.scopes.split()))
        with self._lock:
            if len(self._cache) > 10_000:
                self._cache.clear()
            self._cache[digest] = (now, principal)
        return principal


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
        principal = state.verifier.verify(state.db.read, token.strip())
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
