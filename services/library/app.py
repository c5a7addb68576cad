"""The library's FastAPI application: ``create_app(settings)``."""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.middleware.cors import CORSMiddleware
from fastapi.openapi.utils import get_openapi
from fastapi.responses import JSONResponse
from sqlalchemy import text

from services.library import schemas
from services.library.auth import TokenVerifier, ensure_token
from services.library.db import Database
from services.library.events import EventSink, NoEvents
from services.library.problems import (
    PROBLEM_MEDIA_TYPE,
    Problem,
    install_problem_handlers,
    problem_response,
    problem_responses,
)
from services.library.routes import router
from services.library.routing import BodyLimitMiddleware
from services.library.settings import LibrarySettings
from services.library.store import VersionBodyCache
from services.library.writer import WriteQueue

log = logging.getLogger("graspcycle.library")
BOOTSTRAP_TOKEN_NAME = "bootstrap"


def create_app(settings: LibrarySettings, events: EventSink | None = None, db: Database | None = None) -> FastAPI:
    """Build the app on a migrated database (NotMigratedError otherwise, unless auto_migrate).

    With ``settings.bootstrap_token`` set, that token is made valid with the admin scope
    under the name ``bootstrap`` before the first request.
    """
    db = db or Database(settings.resolved_database_url())
    if settings.auto_migrate:
        db.upgrade()
    db.check_migrated()
    if settings.bootstrap_token:
        with db.write() as session:
            ensure_token(session, BOOTSTRAP_TOKEN_NAME, settings.bootstrap_token, ["admin"])

    app = FastAPI(
        title="graspcycle library",
        version="1",
        summary="Grasp primitives (VSG + DMP) with numbered versions, aliases, provenance and a change feed.",
        docs_url="/docs",
        redoc_url=None,
        # No OpenTelemetry here; FastAPI's per-request check for configured providers cost ~5% of a request.
        telemetry={"tracing": False, "metrics": False, "logs": False},
    )
    app.state.db = db
    app.state.settings = settings
    app.state.verifier = TokenVerifier()
    app.state.writer = WriteQueue(db, events or NoEvents())
    app.state.version_cache = VersionBodyCache()
    install_problem_handlers(app)
    app.include_router(router)
    _add_health_routes(app)
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_body_bytes)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=list(settings.cors_origins),
            allow_methods=["GET", "POST", "PUT", "PATCH", "DELETE"],
            allow_headers=["Authorization", "Content-Type", "If-Match", "If-None-Match", "Idempotency-Key"],
            expose_headers=["ETag", "Location"],
        )
    app.openapi = lambda: _openapi(app)  # type: ignore[method-assign]
    return app


def _add_health_routes(app: FastAPI) -> None:
    @app.get(
        "/healthz",
        operation_id="health",
        response_model=schemas.Health,
        tags=["health"],
        responses=problem_responses(500),
    )
    async def healthz() -> dict[str, str]:
        """The process is up (no auth)."""
        return {"status": "ok"}

    @app.get(
        "/readyz",
        operation_id="ready",
        response_model=schemas.Readiness,
        tags=["health"],
        responses=problem_responses(500, 503),
    )
    def readyz(request: Request) -> Any:
        """The database answers and is migrated to this code's head (no auth)."""
        db: Database = request.app.state.db
        try:
            with db.read() as session:
                session.execute(text("SELECT 1"))
            current, head = db.current_revision(), db.head_revision()
        except Exception as exc:  # noqa: BLE001 - any database failure means "not ready"
            return problem_response(
                request, 503, "Service Unavailable", f"database unreachable: {type(exc).__name__}", kind="not-ready"
            )
        if current != head:
            return problem_response(
                request, 503, "Service Unavailable", f"database at migration {current}, needs {head}", kind="not-ready"
            )
        return JSONResponse({"status": "ready", "database": db.engine.dialect.name, "migration": current})


def _openapi(app: FastAPI) -> dict[str, Any]:
    """FastAPI's document plus the Problem schema and the bearer scheme on every /v1 operation."""
    if app.openapi_schema is None:
        schema = get_openapi(title=app.title, version=app.version, summary=app.summary, routes=app.routes)
        components = schema.setdefault("components", {})
        problem = Problem.model_json_schema(ref_template="#/components/schemas/{model}")
        components.setdefault("schemas", {}).update(problem.pop("$defs", {}), Problem=problem)
        components["securitySchemes"] = {
            "HTTPBearer": {
                "type": "http",
                "scheme": "bearer",
                "description": "Library token `gc_<prefix>_<secret>`; scopes read < write < admin",
            }
        }
        for path, operations in schema["paths"].items():
            if path.startswith("/v1/"):
                for operation in operations.values():
                    operation["security"] = [{"HTTPBearer": []}]
        app.openapi_schema = schema
    return app.openapi_schema


__all__ = ["create_app", "PROBLEM_MEDIA_TYPE"]
