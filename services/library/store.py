"""The library's operations on the database, one function per API action.

Each mutating function runs inside a caller's write transaction (``Database.write``),
appends its audit entries to the session and returns them, so the caller can publish the
matching LibraryEvents after the commit.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import json
import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

from sqlalchemy import Connection, Dialect, Text, bindparam, cast, select
from sqlalchemy.dialects.postgresql import JSONB
from sqlalchemy.orm import Session, selectinload

from services.library import schemas
from services.library.jsonio import dumps
from services.library.models import (
    Alias,
    AliasChange,
    AuditEntry,
    Demonstration,
    Primitive,
    PrimitiveTag,
    PrimitiveVersion,
    VersionDemonstration,
    utc_now,
)
from services.library.prepared import Prepared, PreparedSet
from services.library.problems import ProblemError

LATEST = "latest"
"""The alias the library moves to every new version itself."""


# -- hashing and cursors ---------------------------------------------------------------
def canonical_json(value: Any) -> bytes:
    """Sorted keys, no whitespace, UTF-8, finite numbers only: the bytes that get hashed."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode()


def content_sha256(value: Any) -> str:
    return hashlib.sha256(canonical_json(value)).hexdigest()


def encode_cursor(last_id: int) -> str:
    return base64.urlsafe_b64encode(f"id:{last_id}".encode()).decode().rstrip("=")


def decode_cursor(cursor: str | None) -> int:
    if not cursor:
        return 0
    try:
        text = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4)).decode()
        kind, _, value = text.partition(":")
        if kind != "id" or not value.isdigit():
            raise ValueError(text)
        return int(value)
    except (ValueError, binascii.Error, UnicodeDecodeError):
        raise ProblemError(
            422, "Unprocessable Content", "`cursor` is not one this API gave out.", kind="bad-cursor"
        ) from None


def fingers_mask(fingers: list[int]) -> int:
    return sum(1 << f for f in set(fingers))


def fingers_list(mask: int) -> list[int]:
    return [f for f in range(5) if mask >> f & 1]


# -- entity tags -----------------------------------------------------------------------
def primitive_etag(p: Primitive) -> str:
    return f'"p{p.id}r{p.row_version}"'


def alias_etag(a: Alias) -> str:
    return f'"a{a.id}r{a.row_version}"'


def require_match(if_match: str | None, current: str, what: str) -> None:
    """RFC 9110 If-Match with strong comparison: 428 without the header, 412 when stale."""
    if if_match is None:
        raise ProblemError(
            428,
            "Precondition Required",
            f"Send If-Match with the ETag of the {what} you read.",
            kind="if-match-required",
        )
    tags = [t.strip() for t in if_match.split(",")]
    if "*" not in tags and current not in tags:
        raise ProblemError(
            412,
            "Precondition Failed",
            f"The {what} changed since you read it (its ETag is now {current}).",
            kind="stale",
            headers={"ETag": current},
        )


def _audit(
    session: Session,
    actor: str,
    action: str,
    target: str,
    primitive: str | None = None,
    version: int | None = None,
    before: str | None = None,
    after: str | None = None,
) -> dict[str, Any]:
    """Append an audit entry; returns it as ``audit_out`` gives it (for the event published after commit)."""
    values = {
        "at": utc_now(),
        "actor": actor,
        "action": action,
        "target": target,
        "primitive": primitive,
        "version": version,
        "before_sha256": before,
        "after_sha256": after,
    }
    entry_id = session.connection().execute(_INSERT_AUDIT, values).scalar_one()
    return {"id": entry_id} | values


# -- primitives ------------------------------------------------------------------------
def _metadata(p: Primitive) -> dict[str, Any]:
    return {
        "name": p.name,
        "grasp_type": p.grasp_type,
        "fingers": fingers_list(p.fingers_mask),
        "volar": p.volar,
        "hand_model": p.hand_model,
        "description": p.description,
        "tags": sorted(t.tag for t in p.tags),
        "deleted": p.deleted_at is not None,
    }


def primitive_out(p: Primitive) -> dict[str, Any]:
    return {
        "name": p.name,
        "grasp_type": p.grasp_type,
        "fingers": fingers_list(p.fingers_mask),
        "volar": p.volar,
        "hand_model": p.hand_model,
        "description": p.description,
        "tags": [t.tag for t in p.tags],
        "row_version": p.row_version,
        "latest_version": p.latest_version or None,
        "aliases": {a.name: a.version_number for a in p.aliases},
        "created_at": p.created_at,
        "updated_at": p.updated_at,
    }


def _load_primitive(session: Session, name: str, *, lock: bool = False) -> Primitive:
    query = (
        select(Primitive)
        .where(Primitive.name == name)
        .options(selectinload(Primitive.tags), selectinload(Primitive.aliases))
    )
    p = session.scalar((query.with_for_update() if lock else query).execution_options(populate_existing=True))
    if p is None:
        raise ProblemError(404, "Not Found", f"No primitive named {name!r}.", kind="no-such-primitive")
    if p.deleted_at is not None:
        raise ProblemError(410, "Gone", f"Primitive {name!r} was deleted.", kind="primitive-deleted")
    return p


def get_primitive(session: Session, name: str) -> Primitive:
    return _load_primitive(session, name)


def create_primitive(
    session: Session, actor: str, body: schemas.PrimitiveCreate
) -> tuple[Primitive, list[dict[str, Any]]]:
    if session.scalar(select(Primitive.id).where(Primitive.name == body.name)) is not None:
        raise ProblemError(409, "Conflict", f"A primitive named {body.name!r} exists (or existed).", kind="name-taken")
    now = utc_now()
    p = Primitive(
        name=body.name,
        grasp_type=body.grasp_type,
        fingers_mask=fingers_mask(body.fingers),
        volar=body.volar,
        hand_model=body.hand_model,
        description=body.description,
        tags=[PrimitiveTag(tag=t) for t in sorted(set(body.tags))],
        aliases=[],
        row_version=1,
        latest_version=0,
        created_at=now,
        updated_at=now,
    )
    session.add(p)
    session.flush()
    entry = _audit(
        session, actor, "primitive.created", f"primitive:{p.name}", p.name, after=content_sha256(_metadata(p))
    )
    return p, [entry]


def list_primitives(
    session: Session,
    *,
    grasp_type: str | None,
    fingers: list[int],
    volar: bool | None,
    tags: list[str],
    limit: int,
    cursor: str | None,
) -> tuple[list[Primitive], str | None]:
    query = select(Primitive).where(Primitive.deleted_at.is_(None), Primitive.id > decode_cursor(cursor))
    if grasp_type is not None:
        query = query.where(Primitive.grasp_type == grasp_type)
    if fingers:
        mask = fingers_mask(fingers)
        query = query.where(Primitive.fingers_mask.op("&")(mask) == mask)
    if volar is not None:
        query = query.where(Primitive.volar.is_(volar))
    for tag in set(tags):
        query = query.where(
            select(PrimitiveTag.primitive_id)
            .where(PrimitiveTag.primitive_id == Primitive.id, PrimitiveTag.tag == tag)
            .exists()
        )
    query = (
        query.order_by(Primitive.id)
        .limit(limit + 1)
        .options(selectinload(Primitive.tags), selectinload(Primitive.aliases))
    )
    rows = list(session.scalars(query))
    more = len(rows) > limit
    rows = rows[:limit]
    return rows, encode_cursor(rows[-1].id) if more else None


def patch_primitive(
    session: Session, actor: str, name: str, if_match: str | None, patch: dict[str, Any]
) -> tuple[Primitive, list[dict[str, Any]]]:
    p = _load_primitive(session, name, lock=True)
    require_match(if_match, primitive_etag(p), "primitive")
    before = content_sha256(_metadata(p))
    current = {"description": p.description, "tags": [t.tag for t in p.tags]}
    merged = merge_patch(current, patch)
    try:
        result = schemas.PrimitivePatch.model_validate(merged)
    except ValueError as exc:  # pydantic.ValidationError is a ValueError
        raise ProblemError(
            422,
            "Unprocessable Content",
            "The merge patch may change `description` and `tags` only, to valid values: " + str(exc).splitlines()[0],
            kind="bad-patch",
        ) from None
    p.description = result.description or ""
    wanted = sorted(set(result.tags or []))
    if wanted != [t.tag for t in p.tags]:
        p.tags = [PrimitiveTag(tag=t) for t in wanted]
    after = content_sha256(_metadata(p))
    if after == before:
        return p, []
    _touch(p)
    session.flush()
    entry = _audit(session, actor, "primitive.updated", f"primitive:{name}", name, before=before, after=after)
    return p, [entry]


def merge_patch(target: Any, patch: Any) -> Any:
    """RFC 7396 JSON merge patch of ``patch`` onto ``target``."""
    if not isinstance(patch, dict):
        return patch
    result = dict(target) if isinstance(target, dict) else {}
    for key, value in patch.items():
        if value is None:
            result.pop(key, None)
        else:
            result[key] = merge_patch(result.get(key), value)
    return result


def delete_primitive(session: Session, actor: str, name: str, if_match: str | None) -> list[dict[str, Any]]:
    p = _load_primitive(session, name, lock=True)
    require_match(if_match, primitive_etag(p), "primitive")
    before = content_sha256(_metadata(p))
    p.deleted_at = utc_now()
    _touch(p)
    session.flush()
    return [_audit(session, actor, "primitive.deleted", f"primitive:{name}", name, before=before)]


def _touch(p: Primitive) -> None:
    p.row_version += 1
    p.updated_at = utc_now()


# -- versions --------------------------------------------------------------------------
def version_out(v: PrimitiveVersion, primitive: str, *, with_payload: bool) -> dict[str, Any]:
    out = {
        "primitive": primitive,
        "number": v.number,
        "content_sha256": v.content_sha256,
        "parent": v.parent_number,
        "producer": v.producer,
        "status": v.status,
        "metrics": v.metrics,
        "demonstrations": [d.id for d in v.demonstrations],
        "created_at": v.created_at,
        "created_by": v.created_by,
    }
    if with_payload:
        out["payload"] = v.payload
    return out


# The hot write path (create_version) runs Core statements compiled once per dialect on the
# DBAPI cursor (``prepared.Prepared``): no ORM unit of work and no per-statement execution
# machinery of SQLAlchemy runs per request.
_P, _V, _A = Primitive.__table__, PrimitiveVersion.__table__, Alias.__table__
_AUDIT_COLUMNS = ("at", "actor", "action", "target", "primitive", "version", "before_sha256", "after_sha256")
_SELECT_PARENT = (
    select(
        _P.c.id,
        _P.c.grasp_type,
        _P.c.fingers_mask,
        _P.c.volar,
        _P.c.hand_model,
        _P.c.latest_version,
        _P.c.deleted_at,
        _A.c.id.label("latest_alias_id"),
        _A.c.version_number.label("latest_alias_number"),
        select(_V.c.id)
        .where(_V.c.primitive_id == _P.c.id, _V.c.content_sha256 == bindparam("b_sha"))
        .scalar_subquery()
        .label("same_content_id"),
    )
    .select_from(_P.outerjoin(_A, (_A.c.primitive_id == _P.c.id) & (_A.c.name == bindparam("b_alias"))))
    .where(_P.c.name == bindparam("b_name"))
    .with_for_update(of=_P)
)
"""The parent row (locked), its ``latest`` alias and a version with the same content, in one statement."""
_INSERT_AUDIT = AuditEntry.__table__.insert().returning(AuditEntry.__table__.c.id)


def _version_statements(dialect: Dialect) -> dict[str, Prepared]:
    payload = bindparam("b_payload", type_=Text())  # the canonical JSON text, serialised once
    if dialect.name == "postgresql":
        payload = cast(payload, JSONB)
    return {
        "select_parent": Prepared(_SELECT_PARENT, dialect),
        "insert_version": Prepared(
            _V.insert().values(payload=payload).returning(_V.c.id),
            dialect,
            ("primitive_id", "number", "content_sha256", "parent_number", "producer", "metrics", "status")
            + ("created_by", "created_at"),
        ),
        "insert_version_demo": Prepared(
            VersionDemonstration.__table__.insert(), dialect, ("version_id", "demonstration_id")
        ),
        "bump_parent": Prepared(
            _P.update()
            .where(_P.c.id == bindparam("b_pid"))
            .values(
                latest_version=bindparam("b_number"), row_version=_P.c.row_version + 1, updated_at=bindparam("b_now")
            ),
            dialect,
        ),
        "insert_alias": Prepared(
            _A.insert().returning(_A.c.id), dialect, ("primitive_id", "name", "version_number", "row_version")
            + ("updated_at",)
        ),
        "move_alias": Prepared(
            _A.update()
            .where(_A.c.id == bindparam("b_id"))
            .values(
                version_number=bindparam("b_number"), row_version=_A.c.row_version + 1, updated_at=bindparam("b_now")
            ),
            dialect,
        ),
        "insert_alias_change": Prepared(
            AliasChange.__table__.insert(),
            dialect,
            ("alias_id", "previous_number", "version_number", "actor", "changed_at"),
        ),
        "insert_audit": Prepared(_INSERT_AUDIT, dialect, _AUDIT_COLUMNS),
    }


_VERSION_SQL = PreparedSet(_version_statements)


@dataclass(frozen=True)
class PreparedPayload:
    """A version payload in its stored form, made before the write: document, canonical JSON, hash."""

    document: dict[str, Any]
    canonical: str
    sha256: str


def prepare_payload(payload: schemas.PrimitivePayload) -> PreparedPayload:
    """Serialise once (outside the write transaction): the canonical text is hashed, stored and answered."""
    document = payload.model_dump(mode="json", exclude_unset=True)
    canonical = canonical_json(document)
    return PreparedPayload(document, canonical.decode(), hashlib.sha256(canonical).hexdigest())


def render_version(out: dict[str, Any], canonical_payload: str) -> bytes:
    """The JSON of ``version_out(..., with_payload=True)`` from a version without its payload and the
    payload's canonical text, which is spliced in rather than encoded again."""
    head = dumps(out)
    return f'{head[:-1]},"payload":{canonical_payload}}}'.encode()


def create_version(
    session: Session, actor: str, name: str, body: schemas.VersionCreate, prepared: PreparedPayload
) -> tuple[dict[str, Any], PreparedPayload, bool, list[dict[str, Any]]]:
    """Add the next numbered version, or return the existing one with identical content.

    ``prepared`` is ``prepare_payload(body.payload)``. The parent primitive row is locked
    (``FOR UPDATE``; SQLite holds the database write lock already) so concurrent writers get
    consecutive numbers with no gaps. Returns the version as ``version_out`` gives it but
    without its payload, the payload (the existing version's when the content exists), whether
    it is new, and the audit entries.
    """
    conn = session.connection()
    sql = _VERSION_SQL.for_dialect(conn.dialect)
    payload, digest = body.payload, prepared.sha256
    row = sql["select_parent"].one_or_none(conn, {"b_name": name, "b_sha": digest, "b_alias": LATEST})
    if row is None:
        raise ProblemError(404, "Not Found", f"No primitive named {name!r}.", kind="no-such-primitive")
    (pid, grasp_type, mask, volar, hand_model, latest, deleted_at, alias_id, alias_number, same_id) = row
    if deleted_at is not None:
        raise ProblemError(410, "Gone", f"Primitive {name!r} was deleted.", kind="primitive-deleted")
    mismatched = [
        field
        for field, theirs, ours in (
            ("grasp_type", payload.grasp_type, grasp_type),
            ("fingers", fingers_mask(payload.fingers), mask),
            ("volar", payload.volar, bool(volar)),
            ("hand_model", payload.hand_model, hand_model),
        )
        if theirs != ours
    ]
    if mismatched:
        raise ProblemError(
            422,
            "Unprocessable Content",
            f"payload {', '.join(mismatched)} differ from primitive {name!r}.",
            kind="payload-mismatch",
        )
    if same_id is not None:
        existing = version_out(load_version(session, same_id), name, with_payload=True)
        document = existing.pop("payload")
        return existing, PreparedPayload(document, canonical_json(document).decode(), digest), False, []
    parent = body.parent if body.parent is not None else (latest or None)
    if parent is not None and parent > latest:
        raise ProblemError(
            422, "Unprocessable Content", f"parent version {parent} does not exist.", kind="no-such-parent"
        )
    demo_ids = [d.id for d in _load_demonstrations(session, body.demonstrations)]
    number, now = latest + 1, utc_now()
    version_id = sql["insert_version"].scalar(
        conn,
        {
            "primitive_id": pid,
            "number": number,
            "b_payload": prepared.canonical,
            "content_sha256": digest,
            "parent_number": parent,
            "producer": body.producer,
            "metrics": body.metrics,
            "status": body.status,
            "created_by": actor,
            "created_at": now,
        },
    )
    for demo_id in demo_ids:
        sql["insert_version_demo"].run(conn, {"version_id": version_id, "demonstration_id": demo_id})
    sql["bump_parent"].run(conn, {"b_pid": pid, "b_number": number, "b_now": now})
    if alias_id is None:
        alias_id, previous = (
            sql["insert_alias"].scalar(
                conn,
                {"primitive_id": pid, "name": LATEST, "version_number": number, "row_version": 1, "updated_at": now},
            ),
            None,
        )
    else:
        previous = alias_number
        sql["move_alias"].run(conn, {"b_id": alias_id, "b_number": number, "b_now": now})
    sql["insert_alias_change"].run(
        conn,
        {"alias_id": alias_id, "previous_number": previous, "version_number": number, "actor": actor, "changed_at": now},
    )
    entry = {
        "at": now,
        "actor": actor,
        "action": "version.created",
        "target": f"primitive:{name}/versions/{number}",
        "primitive": name,
        "version": number,
        "before_sha256": None,
        "after_sha256": digest,
    }
    entry = {"id": sql["insert_audit"].scalar(conn, entry)} | entry
    out = {
        "primitive": name,
        "number": number,
        "content_sha256": digest,
        "parent": parent,
        "producer": body.producer,
        "status": body.status,
        "metrics": body.metrics,
        "demonstrations": demo_ids,
        "created_at": now,
        "created_by": actor,
    }
    return out, prepared, True, [entry]


def _load_demonstrations(session: Session, ids: list[int]) -> list[Demonstration]:
    wanted = sorted(set(ids))
    if not wanted:
        return []
    found = list(session.scalars(select(Demonstration).where(Demonstration.id.in_(wanted)).order_by(Demonstration.id)))
    missing = set(wanted) - {d.id for d in found}
    if missing:
        raise ProblemError(
            422, "Unprocessable Content", f"no demonstrations with ids {sorted(missing)}.", kind="no-such-demonstration"
        )
    return found


def list_versions(
    session: Session, name: str, limit: int, cursor: str | None
) -> tuple[list[PrimitiveVersion], str | None]:
    p = _load_primitive(session, name)
    after = decode_cursor(cursor)
    rows = list(
        session.scalars(
            select(PrimitiveVersion)
            .where(PrimitiveVersion.primitive_id == p.id, PrimitiveVersion.number > after)
            .order_by(PrimitiveVersion.number)
            .limit(limit + 1)
            .options(selectinload(PrimitiveVersion.demonstrations))
        )
    )
    more = len(rows) > limit
    rows = rows[:limit]
    return rows, encode_cursor(rows[-1].number) if more else None


_RESOLVE_NUMBER = (
    select(_P.c.deleted_at, _V.c.id.label("version_id"), _V.c.number, _V.c.content_sha256)
    .select_from(_P.outerjoin(_V, (_V.c.primitive_id == _P.c.id) & (_V.c.number == bindparam("b_number"))))
    .where(_P.c.name == bindparam("b_name"))
)
_RESOLVE_ALIAS = (
    select(_P.c.deleted_at, _A.c.id.label("alias_id"), _V.c.id.label("version_id"), _V.c.number, _V.c.content_sha256)
    .select_from(
        _P.outerjoin(_A, (_A.c.primitive_id == _P.c.id) & (_A.c.name == bindparam("b_alias"))).outerjoin(
            _V, (_V.c.primitive_id == _P.c.id) & (_V.c.number == _A.c.version_number)
        )
    )
    .where(_P.c.name == bindparam("b_name"))
)


def resolve_version(conn: Connection, name: str, ref: str) -> tuple[int, int, str]:
    """(row id, number, content hash) of version ``ref`` of ``name``: a number or an alias name.

    One prebuilt statement: this is the executor's hot read path.
    """
    by_number = ref.isdigit()
    if by_number:
        row = conn.execute(_RESOLVE_NUMBER, {"b_name": name, "b_number": int(ref)}).one_or_none()
    else:
        row = conn.execute(_RESOLVE_ALIAS, {"b_name": name, "b_alias": ref}).one_or_none()
    if row is None:
        raise ProblemError(404, "Not Found", f"No primitive named {name!r}.", kind="no-such-primitive")
    if row.deleted_at is not None:
        raise ProblemError(410, "Gone", f"Primitive {name!r} was deleted.", kind="primitive-deleted")
    if not by_number and row.alias_id is None:
        raise ProblemError(404, "Not Found", f"Primitive {name!r} has no alias {ref!r}.", kind="no-such-alias")
    if row.version_id is None:
        raise ProblemError(404, "Not Found", f"Primitive {name!r} has no version {ref}.", kind="no-such-version")
    return row.version_id, row.number, row.content_sha256


def load_version(session: Session, version_id: int) -> PrimitiveVersion:
    return session.scalars(
        select(PrimitiveVersion)
        .where(PrimitiveVersion.id == version_id)
        .options(selectinload(PrimitiveVersion.demonstrations))
    ).one()


class VersionBodyCache:
    """JSON bodies of versions by row id. Versions are immutable, so entries never go stale."""

    def __init__(self, capacity: int = 2048) -> None:
        self.capacity = capacity
        self._bodies: OrderedDict[int, bytes] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, version_id: int) -> bytes | None:
        with self._lock:
            body = self._bodies.get(version_id)
            if body is not None:
                self._bodies.move_to_end(version_id)
            return body

    def put(self, version_id: int, body: bytes) -> None:
        with self._lock:
            self._bodies[version_id] = body
            if len(self._bodies) > self.capacity:
                self._bodies.popitem(last=False)


# -- aliases ---------------------------------------------------------------------------
def alias_out(a: Alias, primitive: str) -> dict[str, Any]:
    return {
        "primitive": primitive,
        "name": a.name,
        "version": a.version_number,
        "row_version": a.row_version,
        "updated_at": a.updated_at,
    }


def _set_alias(session: Session, p: Primitive, alias_name: str, number: int, actor: str) -> tuple[Alias, int | None]:
    alias = next((a for a in p.aliases if a.name == alias_name), None)
    previous = None if alias is None else alias.version_number
    if alias is None:
        alias = Alias(primitive=p, name=alias_name, version_number=number, row_version=1, updated_at=utc_now())
        session.add(alias)
    else:
        alias.version_number, alias.updated_at = number, utc_now()
        alias.row_version += 1
    session.flush()
    session.add(
        AliasChange(
            alias_id=alias.id, previous_number=previous, version_number=number, actor=actor, changed_at=utc_now()
        )
    )
    return alias, previous


def get_alias(session: Session, name: str, alias_name: str) -> tuple[Primitive, Alias]:
    p = _load_primitive(session, name)
    alias = next((a for a in p.aliases if a.name == alias_name), None)
    if alias is None:
        raise ProblemError(404, "Not Found", f"Primitive {name!r} has no alias {alias_name!r}.", kind="no-such-alias")
    return p, alias


def put_alias(
    session: Session, actor: str, name: str, alias_name: str, number: int, if_match: str | None
) -> tuple[Alias, bool, list[dict[str, Any]]]:
    """Point an alias at a version; If-Match is required once the alias exists."""
    p = _load_primitive(session, name, lock=True)
    alias = next((a for a in p.aliases if a.name == alias_name), None)
    if alias is not None:
        require_match(if_match, alias_etag(alias), "alias")
    elif if_match is not None and if_match.strip() != "*":
        raise ProblemError(412, "Precondition Failed", f"Alias {alias_name!r} does not exist yet.", kind="stale")
    if not 1 <= number <= p.latest_version:
        raise ProblemError(
            422, "Unprocessable Content", f"Primitive {name!r} has no version {number}.", kind="no-such-version"
        )
    if alias is not None and alias.version_number == number:
        return alias, False, []
    previous = None if alias is None else alias.version_number
    alias, _ = _set_alias(session, p, alias_name, number, actor)
    _touch(p)
    session.flush()
    target_sha = _version_sha(session, p.id, number)
    action = "alias.created" if previous is None else "alias.updated"
    entry = _audit(
        session,
        actor,
        action,
        f"primitive:{name}/aliases/{alias_name}",
        name,
        number,
        before=None if previous is None else _version_sha(session, p.id, previous),
        after=target_sha,
    )
    return alias, previous is None, [entry]


def _version_sha(session: Session, primitive_id: int, number: int) -> str | None:
    return session.scalar(
        select(PrimitiveVersion.content_sha256).where(
            PrimitiveVersion.primitive_id == primitive_id, PrimitiveVersion.number == number
        )
    )


def alias_history(session: Session, name: str, alias_name: str) -> list[AliasChange]:
    _, alias = get_alias(session, name, alias_name)
    return list(session.scalars(select(AliasChange).where(AliasChange.alias_id == alias.id).order_by(AliasChange.id)))


# -- demonstrations --------------------------------------------------------------------
def demonstration_out(d: Demonstration, *, with_data: bool) -> dict[str, Any]:
    out = {
        "id": d.id,
        "source": d.source,
        "robot": d.robot,
        "object_id": d.object_id,
        "modality": d.modality,
        "data_uri": d.data_uri,
        "content_sha256": d.content_sha256,
        "created_at": d.created_at,
    }
    if with_data:
        out |= {"data": d.data, "created_by": d.created_by}
    return out


def create_demonstration(
    session: Session, actor: str, body: schemas.DemonstrationCreate
) -> tuple[Demonstration, bool, list[dict[str, Any]]]:
    """Store a demonstration's provenance; the same content returns the existing record."""
    if (body.data is None) == (body.data_uri is None):
        raise ProblemError(
            422, "Unprocessable Content", "Give exactly one of `data` and `data_uri`.", kind="bad-demonstration"
        )
    if body.data is not None:
        digest = content_sha256(body.data)
        if body.content_sha256 is not None and body.content_sha256 != digest:
            raise ProblemError(
                422,
                "Unprocessable Content",
                f"content_sha256 does not match the data (it hashes to {digest}).",
                kind="hash-mismatch",
            )
    elif body.content_sha256 is None:
        raise ProblemError(
            422,
            "Unprocessable Content",
            "A referenced demonstration needs its content_sha256.",
            kind="bad-demonstration",
        )
    else:
        digest = body.content_sha256
    existing = session.scalar(select(Demonstration).where(Demonstration.content_sha256 == digest))
    if existing is not None:
        return existing, False, []
    demo = Demonstration(
        source=body.source,
        robot=body.robot,
        object_id=body.object_id,
        modality=body.modality,
        data=body.data,
        data_uri=body.data_uri,
        content_sha256=digest,
        created_by=actor,
        created_at=utc_now(),
    )
    session.add(demo)
    session.flush()
    entry = _audit(session, actor, "demonstration.created", f"demonstration:{demo.id}", after=digest)
    return demo, True, [entry]


def get_demonstration(session: Session, demo_id: int) -> Demonstration:
    demo = session.get(Demonstration, demo_id)
    if demo is None:
        raise ProblemError(404, "Not Found", f"No demonstration {demo_id}.", kind="no-such-demonstration")
    return demo


def list_demonstrations(
    session: Session, object_id: str | None, limit: int, cursor: str | None
) -> tuple[list[Demonstration], str | None]:
    query = select(Demonstration).where(Demonstration.id > decode_cursor(cursor))
    if object_id is not None:
        query = query.where(Demonstration.object_id == object_id)
    rows = list(session.scalars(query.order_by(Demonstration.id).limit(limit + 1)))
    more = len(rows) > limit
    rows = rows[:limit]
    return rows, encode_cursor(rows[-1].id) if more else None


# -- change feed -----------------------------------------------------------------------
def audit_out(e: AuditEntry) -> dict[str, Any]:
    return {
        "id": e.id,
        "at": e.at,
        "actor": e.actor,
        "action": e.action,
        "target": e.target,
        "primitive": e.primitive,
        "version": e.version,
        "before_sha256": e.before_sha256,
        "after_sha256": e.after_sha256,
    }


def list_events(session: Session, after: int, limit: int) -> list[dict[str, Any]]:
    return list(session.scalars(select(AuditEntry).where(AuditEntry.id > after).order_by(AuditEntry.id).limit(limit)))
