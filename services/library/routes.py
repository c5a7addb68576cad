"""The ``/v1`` endpoints. Handlers are thin: auth, then one ``store`` call in a transaction.

Every endpoint is ``async``. Reads run their queries on the event loop: they are short and
never wait for a lock (SQLite WAL and PostgreSQL MVCC readers do not block on writers).
Writes hand their unit of work to the group-commit WriteQueue thread and await its commit.
Skipping the thread pool this way doubles throughput.
"""

from __future__ import annotations

import datetime as dt
import json
from collections.abc import Callable
from typing import Annotated, Any

from fastapi import APIRouter, Body, Depends, Header, Path, Query, Request, Response
from fastapi.responses import JSONResponse
from sqlalchemy import delete, select, update
from sqlalchemy.orm import Session

from services.library import schemas, store
from services.library.auth import Principal, authenticate
from services.library.jsonio import LibraryJSONResponse, dumps
from services.library.models import IdempotencyKey, utc_now
from services.library.problems import ProblemError, problem_responses
from services.library.routing import MERGE_PATCH, LibraryRoute
from services.library.writer import WriteQueue

IDEMPOTENCY_STALE = dt.timedelta(seconds=60)
"""An in-flight idempotency key older than this belongs to a request that died; it may be retried."""

router = APIRouter(prefix="/v1", route_class=LibraryRoute)

READ_ERRORS = (401, 403, 404, 410, 422, 500)
WRITE_ERRORS = (401, 403, 404, 409, 410, 413, 415, 422, 500)
ETAG_HEADER = {"ETag": {"description": "Strong entity tag", "schema": {"type": "string"}}}
LOCATION_HEADER = {"Location": {"description": "URL of the created resource", "schema": {"type": "string"}}}


def require(scope: str) -> Callable[..., Any]:
    """A dependency that admits callers whose token has ``scope`` (or a higher one)."""

    async def dependency(request: Request) -> Principal:
        return authenticate(request, scope)

    dependency.required_scope = scope  # type: ignore[attr-defined]  # read by LibraryRoute
    return dependency


Reader = Annotated[Principal, Depends(require("read"))]
Writer = Annotated[Principal, Depends(require("write"))]
Admin = Annotated[Principal, Depends(require("admin"))]
PrimitiveName = Annotated[str, Path(pattern=schemas.NAME_PATTERN, description="Primitive name")]
AliasPath = Annotated[str, Path(pattern=schemas.ALIAS_PATTERN, description="Alias name")]
VersionRef = Annotated[
    str, Path(pattern=r"^([1-9][0-9]{0,8}|[a-z][a-z0-9_.-]{0,63})$", description="Version number or alias name")
]
Limit = Annotated[int, Query(ge=1, le=schemas.MAX_PAGE_SIZE, description="Page size")]
Cursor = Annotated[
    str | None, Query(max_length=64, pattern=r"^[A-Za-z0-9_-]+$", description="`next_cursor` of the previous page")
]
IfMatch = Annotated[str | None, Header(alias="If-Match", max_length=256, description="ETag you read (required)")]
IdempotencyKeyHeader = Annotated[
    str | None,
    Header(
        alias="Idempotency-Key",
        min_length=1,
        max_length=255,
        pattern=r"^[\x21-\x7e]+$",
        description="Repeat a create safely: the same key and body replay the first answer",
    ),
]


def _json(status: int, body: Any, headers: dict[str, str] | None = None) -> JSONResponse:
    return LibraryJSONResponse(body, status_code=status, headers=headers)


def _not_modified(request: Request, etag: str) -> bool:
    header = request.headers.get("if-none-match")
    return header is not None and (header.strip() == "*" or etag in [t.strip() for t in header.split(",")])


async def _mutate(
    request: Request,
    principal: Principal,
    work: Callable[[Session], tuple[int, Any, dict[str, str], list[dict[str, Any]]]],
    *,
    idempotency_key: str | None = None,
    request_body: Any = None,
) -> Response:
    """Run ``work`` through the write queue, keeping the Idempotency-Key promise.

    ``work`` returns status, body (a JSON value, or JSON already rendered as bytes), headers
    and the audit entries to publish.

    With a key: a first short transaction claims it (``in_flight``); the work's own
    transaction stores the answer with it (``done``); a failed request releases it.
    """
    writer: WriteQueue = request.app.state.writer
    key_id = None
    if idempotency_key is not None:
        operation = f"{request.method} {request.url.path}"
        request_hash = store.content_sha256({"operation": operation, "body": request_body})
        replay, key_id = await writer.run(
            lambda session: (_claim_key(session, principal, idempotency_key, operation, request_hash), [])
        )
        if replay is not None:
            return replay

    def unit(session: Session) -> tuple[tuple[int, Any, dict[str, str]], list[dict[str, Any]]]:
        status, body, headers, entries = work(session)
        if key_id is not None:  # stored as plain JSON for replay
            body = json.loads(body if isinstance(body, bytes) else dumps(body))
        if key_id is not None:
            session.execute(
                update(IdempotencyKey)
                .where(IdempotencyKey.id == key_id)
                .values(state="done", response_status=status, response_body=body, response_headers=headers)
            )
        return (status, body, headers), entries

    try:
        status, body, headers = await writer.run(unit)
    except Exception:  # not on cancellation: a unit already running still commits and marks its key
        if key_id is not None:
            await writer.run(
                lambda session: (session.execute(delete(IdempotencyKey).where(IdempotencyKey.id == key_id)), [])
            )
        raise
    if status == 204:
        return Response(status_code=204, headers=headers)
    if isinstance(body, bytes):  # rendered by the unit already
        return Response(body, status_code=status, headers=headers, media_type="application/json")
    return LibraryJSONResponse(body, status_code=status, headers=headers)


def _claim_key(
    session: Session, principal: Principal, key: str, operation: str, request_hash: str
) -> tuple[JSONResponse | None, int | None]:
    row = session.scalar(
        select(IdempotencyKey).where(IdempotencyKey.token_id == principal.token_id, IdempotencyKey.key == key)
    )
    if row is None:
        row = IdempotencyKey(
            token_id=principal.token_id,
            key=key,
            operation=operation,
            request_sha256=request_hash,
            state="in_flight",
            created_at=utc_now(),
        )
        session.add(row)
        session.flush()
        return None, row.id
    if row.request_sha256 != request_hash:
        raise ProblemError(
            422,
            "Unprocessable Content",
            "This Idempotency-Key was used with a different request.",
            kind="idempotency-key-reused",
        )
    if row.state == "done":
        headers = dict(row.response_headers or {}) | {"Idempotent-Replayed": "true"}
        return JSONResponse(row.response_body, status_code=row.response_status, headers=headers), None
    if utc_now() - row.created_at < IDEMPOTENCY_STALE:
        raise ProblemError(
            409,
            "Conflict",
            "A request with this Idempotency-Key is still in flight; retry later.",
            kind="idempotency-in-flight",
            headers={"Retry-After": "1"},
        )
    row.created_at = utc_now()
    return None, row.id


# -- primitives ------------------------------------------------------------------------
@router.get(
    "/primitives",
    operation_id="listPrimitives",
    response_model=schemas.PrimitivePage,
    responses=problem_responses(401, 403, 422, 500),
    tags=["primitives"],
)
async def list_primitives(
    request: Request,
    _: Reader,
    grasp_type: Annotated[schemas.GraspType | None, Query(description="Only this grasp type")] = None,
    fingers: Annotated[
        list[schemas.Finger], Query(max_length=5, description="Only primitives using all these fingers")
    ] = [],  # noqa: B006
    volar: Annotated[bool | None, Query(description="Only with (true) or without (false) palm contact")] = None,
    tag: Annotated[
        list[schemas.Tag], Query(max_length=schemas.MAX_TAGS, description="Only primitives with all these tags")
    ] = [],  # noqa: B006
    limit: Limit = schemas.DEFAULT_PAGE_SIZE,
    cursor: Cursor = None,
) -> JSONResponse:
    """Primitives in creation order, filtered, one page at a time (keyset cursor)."""
    with request.app.state.db.read() as session:
        rows, next_cursor = store.list_primitives(
            session, grasp_type=grasp_type, fingers=fingers, volar=volar, tags=tag, limit=limit, cursor=cursor
        )
        items = [store.primitive_out(p) for p in rows]
    return _json(200, {"items": items, "next_cursor": next_cursor})


@router.post(
    "/primitives",
    operation_id="createPrimitive",
    status_code=201,
    response_model=schemas.Primitive,
    responses={201: {"headers": ETAG_HEADER | LOCATION_HEADER}} | problem_responses(*WRITE_ERRORS),
    tags=["primitives"],
)
async def create_primitive(
    request: Request, principal: Writer, body: schemas.PrimitiveCreate, idempotency_key: IdempotencyKeyHeader = None
) -> JSONResponse:
    """Create a primitive (no versions yet). 409 when the name is taken."""

    def work(session: Session) -> tuple[int, Any, dict[str, str], list[dict[str, Any]]]:
        p, entries = store.create_primitive(session, principal.name, body)
        return (
            201,
            store.primitive_out(p),
            {"ETag": store.primitive_etag(p), "Location": f"/v1/primitives/{p.name}"},
            entries,
        )

    return await _mutate(
        request, principal, work, idempotency_key=idempotency_key, request_body=body.model_dump(mode="json")
    )


@router.get(
    "/primitives/{name}",
    operation_id="getPrimitive",
    response_model=schemas.Primitive,
    responses={200: {"headers": ETAG_HEADER}, 304: {"description": "Not Modified"}} | problem_responses(*READ_ERRORS),
    tags=["primitives"],
)
async def get_primitive(request: Request, _: Reader, name: PrimitiveName) -> Response:
    with request.app.state.db.read() as session:
        p = store.get_primitive(session, name)
        etag = store.primitive_etag(p)
        if _not_modified(request, etag):
            return Response(status_code=304, headers={"ETag": etag})
        out = store.primitive_out(p)
    return _json(200, out, {"ETag": etag})


@router.patch(
    "/primitives/{name}",
    operation_id="updatePrimitive",
    response_model=schemas.Primitive,
    responses={200: {"headers": ETAG_HEADER}} | problem_responses(*WRITE_ERRORS, 412, 428),
    tags=["primitives"],
)
async def update_primitive(
    request: Request,
    principal: Writer,
    name: PrimitiveName,
    patch: Annotated[schemas.PrimitivePatch, Body(media_type=MERGE_PATCH)],
    if_match: IfMatch = None,
) -> JSONResponse:
    """JSON merge patch (RFC 7396) of `description` and `tags`; If-Match is required."""
    document = patch.model_dump(mode="json", exclude_unset=True)

    def work(session: Session) -> tuple[int, Any, dict[str, str], list[dict[str, Any]]]:
        p, entries = store.patch_primitive(session, principal.name, name, if_match, document)
        return 200, store.primitive_out(p), {"ETag": store.primitive_etag(p)}, entries

    return await _mutate(request, principal, work)


@router.delete(
    "/primitives/{name}",
    operation_id="deletePrimitive",
    status_code=204,
    responses=problem_responses(401, 403, 404, 410, 412, 422, 428, 500),
    tags=["primitives"],
)
async def delete_primitive(
    request: Request, principal: Admin, name: PrimitiveName, if_match: IfMatch = None
) -> Response:
    """Soft delete (admin): the primitive disappears from lists and answers 410; its history stays."""

    def work(session: Session) -> tuple[int, Any, dict[str, str], list[dict[str, Any]]]:
        return 204, None, {}, store.delete_primitive(session, principal.name, name, if_match)

    return await _mutate(request, principal, work)


# -- versions --------------------------------------------------------------------------
@router.get(
    "/primitives/{name}/versions",
    operation_id="listVersions",
    response_model=schemas.VersionPage,
    responses=problem_responses(*READ_ERRORS),
    tags=["versions"],
)
async def list_versions(
    request: Request, _: Reader, name: PrimitiveName, limit: Limit = schemas.DEFAULT_PAGE_SIZE, cursor: Cursor = None
) -> JSONResponse:
    """Versions in number order, without payloads."""
    with request.app.state.db.read() as session:
        rows, next_cursor = store.list_versions(session, name, limit, cursor)
        items = [store.version_out(v, name, with_payload=False) for v in rows]
    return _json(200, {"items": items, "next_cursor": next_cursor})


@router.post(
    "/primitives/{name}/versions",
    operation_id="createVersion",
    status_code=201,
    response_model=schemas.Version,
    responses={
        200: {
            "model": schemas.Version,
            "description": "A version with identical content exists; it is returned",
            "headers": ETAG_HEADER | LOCATION_HEADER,
        },
        201: {"description": "Version created", "headers": ETAG_HEADER | LOCATION_HEADER},
    }
    | problem_responses(*WRITE_ERRORS),
    tags=["versions"],
)
async def create_version(
    request: Request,
    principal: Writer,
    name: PrimitiveName,
    body: schemas.VersionCreate,
    idempotency_key: IdempotencyKeyHeader = None,
) -> JSONResponse:
    """Add the next numbered version and move `latest` to it; identical content returns the existing version (200)."""

    prepared = store.prepare_payload(body.payload)  # serialising and hashing stay out of the write transaction

    def work(session: Session) -> tuple[int, Any, dict[str, str], list[dict[str, Any]]]:
        out, stored, created, entries = store.create_version(session, principal.name, name, body, prepared)
        headers = {"ETag": f'"{out["content_sha256"]}"', "Location": f"/v1/primitives/{name}/versions/{out['number']}"}
        return (201 if created else 200), store.render_version(out, stored.canonical), headers, entries

    return await _mutate(
        request, principal, work, idempotency_key=idempotency_key, request_body=body.model_dump(mode="json")
    )


@router.get(
    "/primitives/{name}/versions/{ref}",
    operation_id="getVersion",
    response_model=schemas.Version,
    responses={200: {"headers": ETAG_HEADER}, 304: {"description": "Not Modified"}} | problem_responses(*READ_ERRORS),
    tags=["versions"],
)
async def get_version(request: Request, _: Reader, name: PrimitiveName, ref: VersionRef) -> Response:
    """One version with its payload, by number or alias (`latest`, `stable`, …); ETag is its content hash."""
    state = request.app.state
    with state.db.connect() as conn:
        version_id, number, digest = store.resolve_version(conn, name, ref)
        headers = {"ETag": f'"{digest}"', "Content-Location": f"/v1/primitives/{name}/versions/{number}"}
        if _not_modified(request, headers["ETag"]):
            return Response(status_code=304, headers=headers)
        body = state.version_cache.get(version_id)
        if body is None:
            with Session(bind=conn) as session:
                out = store.version_out(store.load_version(session, version_id), name, with_payload=True)
            body = dumps(out).encode()
            state.version_cache.put(version_id, body)
    return Response(body, media_type="application/json", headers=headers)


# -- aliases ---------------------------------------------------------------------------
@router.get(
    "/primitives/{name}/aliases",
    operation_id="listAliases",
    response_model=schemas.AliasList,
    responses=problem_responses(*READ_ERRORS),
    tags=["aliases"],
)
async def list_aliases(request: Request, _: Reader, name: PrimitiveName) -> JSONResponse:
    with request.app.state.db.read() as session:
        p = store.get_primitive(session, name)
        items = [store.alias_out(a, name) for a in p.aliases]
    return _json(200, {"items": items})


@router.get(
    "/primitives/{name}/aliases/{alias}",
    operation_id="getAlias",
    response_model=schemas.Alias,
    responses={200: {"headers": ETAG_HEADER}} | problem_responses(*READ_ERRORS),
    tags=["aliases"],
)
async def get_alias(request: Request, _: Reader, name: PrimitiveName, alias: AliasPath) -> JSONResponse:
    with request.app.state.db.read() as session:
        _p, a = store.get_alias(session, name, alias)
        out, etag = store.alias_out(a, name), store.alias_etag(a)
    return _json(200, out, {"ETag": etag})


@router.put(
    "/primitives/{name}/aliases/{alias}",
    operation_id="putAlias",
    response_model=schemas.Alias,
    responses={
        200: {"description": "Alias moved", "headers": ETAG_HEADER},
        201: {"model": schemas.Alias, "description": "Alias created", "headers": ETAG_HEADER},
    }
    | problem_responses(*WRITE_ERRORS, 412, 428),
    tags=["aliases"],
)
async def put_alias(
    request: Request,
    principal: Writer,
    name: PrimitiveName,
    alias: AliasPath,
    body: schemas.AliasPut,
    if_match: IfMatch = None,
) -> JSONResponse:
    """Point an alias at a version. Creating needs no If-Match; moving an existing alias requires it."""

    def work(session: Session) -> tuple[int, Any, dict[str, str], list[dict[str, Any]]]:
        a, created, entries = store.put_alias(session, principal.name, name, alias, body.version, if_match)
        return (201 if created else 200), store.alias_out(a, name), {"ETag": store.alias_etag(a)}, entries

    return await _mutate(request, principal, work)


@router.get(
    "/primitives/{name}/aliases/{alias}/history",
    operation_id="getAliasHistory",
    response_model=schemas.AliasHistory,
    responses=problem_responses(*READ_ERRORS),
    tags=["aliases"],
)
async def get_alias_history(request: Request, _: Reader, name: PrimitiveName, alias: AliasPath) -> JSONResponse:
    """Every version the alias pointed at, oldest first."""
    with request.app.state.db.read() as session:
        items = [
            {"previous": c.previous_number, "version": c.version_number, "actor": c.actor, "changed_at": c.changed_at}
            for c in store.alias_history(session, name, alias)
        ]
    return _json(200, {"items": items})


# -- demonstrations --------------------------------------------------------------------
@router.post(
    "/demonstrations",
    operation_id="createDemonstration",
    status_code=201,
    response_model=schemas.Demonstration,
    responses={
        200: {
            "model": schemas.Demonstration,
            "description": "Identical content exists; it is returned",
            "headers": LOCATION_HEADER,
        },
        201: {"description": "Demonstration stored", "headers": LOCATION_HEADER},
    }
    | problem_responses(401, 403, 409, 413, 415, 422, 500),
    tags=["demonstrations"],
)
async def create_demonstration(
    request: Request, principal: Writer, body: schemas.DemonstrationCreate, idempotency_key: IdempotencyKeyHeader = None
) -> JSONResponse:
    """Record a demonstration (provenance of versions), inline or by reference with its SHA-256."""

    def work(session: Session) -> tuple[int, Any, dict[str, str], list[dict[str, Any]]]:
        d, created, entries = store.create_demonstration(session, principal.name, body)
        return (
            (201 if created else 200),
            store.demonstration_out(d, with_data=True),
            {"Location": f"/v1/demonstrations/{d.id}"},
            entries,
        )

    return await _mutate(
        request, principal, work, idempotency_key=idempotency_key, request_body=body.model_dump(mode="json")
    )


@router.get(
    "/demonstrations",
    operation_id="listDemonstrations",
    response_model=schemas.DemonstrationPage,
    responses=problem_responses(401, 403, 422, 500),
    tags=["demonstrations"],
)
async def list_demonstrations(
    request: Request,
    _: Reader,
    object_id: Annotated[str | None, Query(max_length=128, pattern=r"^[A-Za-z0-9][A-Za-z0-9_.:/-]{0,63}$")] = None,
    limit: Limit = schemas.DEFAULT_PAGE_SIZE,
    cursor: Cursor = None,
) -> JSONResponse:
    with request.app.state.db.read() as session:
        rows, next_cursor = store.list_demonstrations(session, object_id, limit, cursor)
        items = [store.demonstration_out(d, with_data=False) for d in rows]
    return _json(200, {"items": items, "next_cursor": next_cursor})


@router.get(
    "/demonstrations/{demo_id}",
    operation_id="getDemonstration",
    response_model=schemas.Demonstration,
    responses=problem_responses(401, 403, 404, 422, 500),
    tags=["demonstrations"],
)
async def get_demonstration(request: Request, _: Reader, demo_id: Annotated[int, Path(ge=1, le=2**53)]) -> JSONResponse:
    with request.app.state.db.read() as session:
        out = store.demonstration_out(store.get_demonstration(session, demo_id), with_data=True)
    return _json(200, out)


# -- change feed -----------------------------------------------------------------------
@router.get(
    "/events",
    operation_id="listEvents",
    response_model=schemas.EventPage,
    responses=problem_responses(401, 403, 422, 500),
    tags=["events"],
)
async def list_events(
    request: Request,
    _: Reader,
    after: Annotated[int, Query(ge=0, le=2**53, description="Last audit id seen (0: from the start)")] = 0,
    limit: Limit = schemas.MAX_PAGE_SIZE,
) -> JSONResponse:
    """The audit log as a change feed: entries with id > `after`, oldest first."""
    with request.app.state.db.read() as session:
        items = [store.audit_out(e) for e in store.list_events(session, after, limit)]
    return _json(200, {"items": items, "last_id": items[-1]["id"] if items else after})
