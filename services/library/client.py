"""A small typed HTTP client of the library, for the learner, the executor and the CLI.

``LibraryClient()`` reads ``GC_LIBRARY_URL`` (default ``http://127.0.0.1:8000``) and
``GC_LIBRARY_TOKEN``. Creating calls send an ``Idempotency-Key`` and are retried with the
same key after a transport error or a 409 "in flight", so a write is stored once however
often it is re-sent. ``get_version`` revalidates its cache with ``If-None-Match``.
Errors raise :class:`LibraryError` carrying the RFC 9457 problem document.
"""

from __future__ import annotations

import json
import os
import threading
import time
import uuid
from collections.abc import Iterator, Sequence
from typing import Any

import httpx

DEFAULT_URL = "http://127.0.0.1:8000"
MERGE_PATCH = "application/merge-patch+json"


class LibraryError(RuntimeError):
    """A problem answer (``status`` and the problem document) or an unreachable library."""

    def __init__(self, status: int, problem: dict[str, Any]) -> None:
        super().__init__(f"library: {status} {problem.get('title', '')}: {problem.get('detail', '')}".rstrip(": "))
        self.status = status
        self.problem = problem


class LibraryClient:
    def __init__(
        self,
        base_url: str | None = None,
        token: str | None = None,
        *,
        http: httpx.Client | None = None,
        timeout_s: float = 10.0,
        retries: int = 5,
    ) -> None:
        token = token or os.environ.get("GC_LIBRARY_TOKEN", "")
        self.http = http or httpx.Client(
            base_url=base_url or os.environ.get("GC_LIBRARY_URL", DEFAULT_URL), timeout=timeout_s
        )
        if token:
            self.http.headers["Authorization"] = f"Bearer {token}"
        self.retries = retries
        self._versions: dict[tuple[str, str], tuple[str, dict[str, Any]]] = {}
        self._lock = threading.Lock()

    def close(self) -> None:
        self.http.close()

    def __enter__(self) -> LibraryClient:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    # -- transport -------------------------------------------------------------------
    def _request(
        self, method: str, path: str, *, ok: Sequence[int] = (200,), idempotent: bool = False, **kwargs: Any
    ) -> httpx.Response:
        """Send, retrying transport errors and 409-in-flight when the request is safe to repeat."""
        attempts = self.retries + 1 if idempotent or method == "GET" else 1
        for attempt in range(attempts):
            last = attempt == attempts - 1
            try:
                response = self.http.request(method, path, **kwargs)
            except httpx.TransportError as exc:
                if last:
                    raise LibraryError(0, {"title": "Library unreachable", "detail": str(exc)}) from exc
                time.sleep(min(0.1 * 2**attempt, 2.0))
                continue
            if response.status_code in ok:
                return response
            problem = _problem(response)
            if response.status_code == 409 and problem.get("type", "").endswith("idempotency-in-flight") and not last:
                time.sleep(float(response.headers.get("retry-after", "1")))
                continue
            raise LibraryError(response.status_code, problem)
        raise AssertionError("unreachable")

    # -- primitives ------------------------------------------------------------------
    def create_primitive(
        self,
        name: str,
        grasp_type: str,
        fingers: Sequence[int],
        volar: bool,
        hand_model: str,
        description: str = "",
        tags: Sequence[str] = (),
    ) -> dict[str, Any]:
        body = {
            "name": name,
            "grasp_type": grasp_type,
            "fingers": list(fingers),
            "volar": volar,
            "hand_model": hand_model,
            "description": description,
            "tags": list(tags),
        }
        return self._request(
            "POST",
            "/v1/primitives",
            ok=(201,),
            json=body,
            idempotent=True,
            headers={"Idempotency-Key": str(uuid.uuid4())},
        ).json()

    def ensure_primitive(
        self,
        name: str,
        grasp_type: str,
        fingers: Sequence[int],
        volar: bool,
        hand_model: str,
        description: str = "",
        tags: Sequence[str] = (),
    ) -> dict[str, Any]:
        """The primitive ``name``, created if it does not exist yet."""
        try:
            return self.create_primitive(name, grasp_type, fingers, volar, hand_model, description, tags)
        except LibraryError as exc:
            if exc.status != 409:
                raise
            return self.get_primitive(name)

    def get_primitive(self, name: str) -> dict[str, Any]:
        return self._request("GET", f"/v1/primitives/{name}").json()

    def list_primitives(
        self,
        *,
        grasp_type: str | None = None,
        fingers: Sequence[int] = (),
        volar: bool | None = None,
        tags: Sequence[str] = (),
        page_size: int = 100,
    ) -> Iterator[dict[str, Any]]:
        """Every matching primitive, following the pagination cursors."""
        params: dict[str, Any] = {"limit": page_size, "fingers": list(fingers), "tag": list(tags)}
        if grasp_type is not None:
            params["grasp_type"] = grasp_type
        if volar is not None:
            params["volar"] = "true" if volar else "false"
        while True:
            page = self._request("GET", "/v1/primitives", params=params).json()
            yield from page["items"]
            if page["next_cursor"] is None:
                return
            params["cursor"] = page["next_cursor"]

    def update_primitive(self, name: str, patch: dict[str, Any]) -> dict[str, Any]:
        """Merge-patch ``description``/``tags``, reading the ETag first (one retry if it went stale)."""
        for attempt in range(2):
            etag = self._request("GET", f"/v1/primitives/{name}").headers["etag"]
            try:
                return self._request(
                    "PATCH",
                    f"/v1/primitives/{name}",
                    content=_json_bytes(patch),
                    headers={"If-Match": etag, "Content-Type": MERGE_PATCH},
                ).json()
            except LibraryError as exc:
                if exc.status != 412 or attempt:
                    raise
        raise AssertionError("unreachable")

    # -- versions --------------------------------------------------------------------
    def create_version(
        self,
        name: str,
        payload: dict[str, Any],
        producer: str,
        *,
        metrics: dict[str, Any] | None = None,
        parent: int | None = None,
        status: str = "candidate",
        demonstrations: Sequence[int] = (),
        idempotency_key: str | None = None,
    ) -> dict[str, Any]:
        """Store a version (201) or get the existing one with the same content (200)."""
        body: dict[str, Any] = {
            "payload": payload,
            "producer": producer,
            "status": status,
            "metrics": metrics or {},
            "demonstrations": list(demonstrations),
        }
        if parent is not None:
            body["parent"] = parent
        return self._request(
            "POST",
            f"/v1/primitives/{name}/versions",
            ok=(200, 201),
            json=body,
            idempotent=True,
            headers={"Idempotency-Key": idempotency_key or str(uuid.uuid4())},
        ).json()

    def get_version(self, name: str, ref: str | int = "latest") -> dict[str, Any]:
        """Version ``ref`` (number or alias) with its payload; cached, revalidated by ETag."""
        key = (name, str(ref))
        with self._lock:
            cached = self._versions.get(key)
        headers = {"If-None-Match": cached[0]} if cached else {}
        response = self._request("GET", f"/v1/primitives/{name}/versions/{ref}", ok=(200, 304), headers=headers)
        if response.status_code == 304 and cached is not None:
            return cached[1]
        version = response.json()
        with self._lock:
            self._versions[key] = (response.headers["etag"], version)
        return version

    def list_versions(self, name: str, page_size: int = 200) -> Iterator[dict[str, Any]]:
        params: dict[str, Any] = {"limit": page_size}
        while True:
            page = self._request("GET", f"/v1/primitives/{name}/versions", params=params).json()
            yield from page["items"]
            if page["next_cursor"] is None:
                return
            params["cursor"] = page["next_cursor"]

    # -- aliases ---------------------------------------------------------------------
    def set_alias(self, name: str, alias: str, version: int) -> dict[str, Any]:
        """Point ``alias`` at ``version`` (created if new; moved with If-Match, one retry if stale)."""
        for attempt in range(2):
            try:
                etag = self._request("GET", f"/v1/primitives/{name}/aliases/{alias}").headers["etag"]
                headers = {"If-Match": etag}
            except LibraryError as exc:
                if exc.status != 404 or exc.problem.get("type", "").endswith("no-such-primitive"):
                    raise
                headers = {}
            try:
                return self._request(
                    "PUT",
                    f"/v1/primitives/{name}/aliases/{alias}",
                    ok=(200, 201),
                    json={"version": version},
                    headers=headers,
                ).json()
            except LibraryError as exc:
                if exc.status != 412 or attempt:
                    raise
        raise AssertionError("unreachable")

    # -- demonstrations and the change feed ------------------------------------------
    def create_demonstration(
        self,
        source: str,
        object_id: str,
        modality: str,
        *,
        robot: str = "armar3b",
        data: Any = None,
        data_uri: str | None = None,
        content_sha256: str | None = None,
    ) -> dict[str, Any]:
        body = {
            "source": source,
            "robot": robot,
            "object_id": object_id,
            "modality": modality,
            "data": data,
            "data_uri": data_uri,
            "content_sha256": content_sha256,
        }
        return self._request(
            "POST",
            "/v1/demonstrations",
            ok=(200, 201),
            json=body,
            idempotent=True,
            headers={"Idempotency-Key": str(uuid.uuid4())},
        ).json()

    def events(self, after: int = 0, limit: int = 200) -> tuple[list[dict[str, Any]], int]:
        """Audit entries with id > ``after`` (oldest first) and the id to pass next time."""
        page = self._request("GET", "/v1/events", params={"after": after, "limit": limit}).json()
        return page["items"], page["last_id"]


def _problem(response: httpx.Response) -> dict[str, Any]:
    try:
        body = response.json()
    except ValueError:
        return {"title": response.reason_phrase, "detail": response.text[:200]}
    return body if isinstance(body, dict) else {"title": response.reason_phrase}


def _json_bytes(value: Any) -> bytes:
    return json.dumps(value, allow_nan=False).encode()
