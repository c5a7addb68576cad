"""Request hygiene shared by every route: body size cap, media types, strict JSON."""

from __future__ import annotations

import json
from collections.abc import Callable, Coroutine
from typing import Any

from fastapi import Request, Response
from fastapi.routing import APIRoute
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from services.library.auth import authenticate
from services.library.jsonio import strict_loads
from services.library.problems import problem_response

BODY_METHODS = {"POST", "PUT", "PATCH"}
MERGE_PATCH = "application/merge-patch+json"


class StrictJSONRequest(Request):
    async def json(self) -> Any:
        if not hasattr(self, "_json"):
            try:
                self._json = strict_loads(await self.body())
            except UnicodeDecodeError as exc:
                raise json.JSONDecodeError("body is not UTF-8", "", exc.start) from None
        return self._json


class LibraryRoute(APIRoute):
    """An APIRoute that answers 415 for a body of the wrong media type and parses JSON strictly.

    PATCH routes take ``application/merge-patch+json`` (RFC 7396), the others ``application/json``.
    The caller is authenticated first, so a request without a valid token learns nothing but 401.
    """

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()
        wants_body = self.body_field is not None
        expected = MERGE_PATCH if "PATCH" in self.methods else "application/json"
        scope = next((s for d in self.dependant.dependencies if (s := getattr(d.call, "required_scope", None))), None)

        async def route(request: Request) -> Response:
            if wants_body and request.method in BODY_METHODS:
                if scope is not None:
                    authenticate(request, scope)
                media = request.headers.get("content-type", "").split(";")[0].strip().lower()
                if media != expected and (media or await request.body()):
                    return problem_response(
                        request,
                        415,
                        "Unsupported Media Type",
                        f"Send the body as {expected}.",
                        kind="media-type",
                        headers={"Accept-Patch" if expected == MERGE_PATCH else "Accept": expected},
                    )
            strict = StrictJSONRequest(request.scope, request.receive)
            if hasattr(request, "_body"):  # already read above: hand it on, the stream is spent
                strict._body = request._body
            return await handler(strict)

        return route


class BodyLimitMiddleware:
    """Refuse request bodies over ``max_bytes`` with a 413 problem before the app sees them."""

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = dict(scope.get("headers") or ()).get(b"content-length")
        if declared is not None and (not declared.isdigit() or int(declared) > self.max_bytes):
            await self._too_large(scope, receive, send)
            return
        if scope["method"] not in BODY_METHODS:  # no route reads their bodies
            await self.app(scope, receive, send)
            return
        chunks: list[bytes] = []
        size = 0
        while True:
            message = await receive()
            if message["type"] != "http.request":
                break
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_bytes:
                await self._too_large(scope, receive, send)
                return
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)

    async def _too_large(self, scope: Scope, receive: Receive, send: Send) -> None:
        request = Request(scope, receive)
        response = problem_response(
            request,
            413,
            "Content Too Large",
            f"Request bodies are limited to {self.max_bytes} bytes.",
            kind="too-large",
        )
        await response(scope, receive, send)
