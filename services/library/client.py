"""HTTP client of the primitive library (``/v1``, bearer token), used by the learner and the executor.

Every creating POST carries an ``Idempotency-Key`` chosen by the caller (the outbox makes
it from the job id), so a request repeated after a timeout or a crash has its effect once.
Errors are sorted for the outbox: :class:`LibraryUnavailable` (no connection, 5xx, 429,
a request with the same key still in flight) is worth retrying; :class:`LibraryRejected`
(any other 4xx, an RFC 9457 problem) is not, and carries the problem's detail.
"""

from __future__ import annotations

from typing import Any

import httpx

DEFAULT_URL = "http://127.0.0.1:8000"
"""The library's default address (``services.library.settings.DEFAULT_PORT``)."""


class LibraryError(RuntimeError):
    """A library call that did not succeed."""


class LibraryUnavailable(LibraryError):
    """The library cannot be reached or asks to retry later."""


class LibraryRejected(LibraryError):
    """The library refused the request (4xx); retrying the same request will not help."""

    def __init__(self, status: int, problem: dict[str, Any]):
        self.status = status
        self.problem = problem
        detail = problem.get("detail") or problem.get("title") or ""
        super().__init__(f"library answered {status}: {detail}")


class LibraryClient:
    """A small synchronous client (httpx) of the endpoints the learner and executor need."""

    def __init__(self, url: str = DEFAULT_URL, token: str = "", timeout_s: float = 5.0):
        self.url = url.rstrip("/")
        self._http = httpx.Client(base_url=self.url, timeout=timeout_s,
                                  headers={"Authorization": f"Bearer {token}"} if token else {})

    def close(self) -> None:
        self._http.close()

    def _call(self, method: str, path: str, *, json: Any = None, params: dict | None = None,
              idempotency_key: str | None = None) -> httpx.Response:
        headers = {"Idempotency-Key": idempotency_key} if idempotency_key else {}
        try:
            response = self._http.request(method, path, json=json, params=params, headers=headers)
        except httpx.HTTPError as exc:
            raise LibraryUnavailable(f"{method} {self.url}{path}: {type(exc).__name__}: {exc}") from exc
        if response.status_code < 400:
            return response
        try:
            problem = response.json()
        except ValueError:
            problem = {"detail": response.text[:200]}
        if not isinstance(problem, dict):
            problem = {"detail": str(problem)[:200]}
        if response.status_code >= 500 or response.status_code == 429 or (
                response.status_code == 409 and "in flight" in str(problem.get("detail", ""))):
            raise LibraryUnavailable(f"{method} {path}: {response.status_code} {problem.get('detail', '')}")
        raise LibraryRejected(response.status_code, problem)

    # ------------------------------------------------------------------ reads

    def ready(self) -> bool:
        try:
            return self._http.get("/readyz").status_code == 200
        except httpx.HTTPError:
            return False

    def primitives(self) -> list[dict]:
        """Every (not deleted) primitive, all pages."""
        items, cursor = [], None
        while True:
            params = {"limit": 200} | ({"cursor": cursor} if cursor else {})
            page = self._call("GET", "/v1/primitives", params=params).json()
            items += page["items"]
            cursor = page.get("next_cursor")
            if not cursor:
                return items

    def primitive(self, name: str) -> dict | None:
        """One primitive, None if it does not exist or was deleted."""
        try:
            return self._call("GET", f"/v1/primitives/{name}").json()
        except LibraryRejected as exc:
            if exc.status in (404, 410):
                return None
            raise

    def version(self, name: str, ref: str | int = "latest") -> dict | None:
        """A version with its payload, None if there is none."""
        try:
            return self._call("GET", f"/v1/primitives/{name}/versions/{ref}").json()
        except LibraryRejected as exc:
            if exc.status in (404, 410):
                return None
            raise

    def versions(self, name: str) -> list[dict]:
        items, cursor = [], None
        while True:
            params = {"limit": 200} | ({"cursor": cursor} if cursor else {})
            page = self._call("GET", f"/v1/primitives/{name}/versions", params=params).json()
            items += page["items"]
            cursor = page.get("next_cursor")
            if not cursor:
                return items

    def demonstration(self, demo_id: int) -> dict:
        return self._call("GET", f"/v1/demonstrations/{demo_id}").json()

    def events(self, after: int = 0) -> tuple[list[dict], int]:
        """Change-feed entries after audit id ``after`` (all pages) and the last id seen."""
        items: list[dict] = []
        while True:
            page = self._call("GET", "/v1/events", params={"after": after, "limit": 200}).json()
            items += page["items"]
            if page["last_id"] == after or not page["items"]:
                return items, after
            after = page["last_id"]

    # ------------------------------------------------------------------ creates

    def create_demonstration(self, body: dict, idempotency_key: str) -> dict:
        return self._call("POST", "/v1/demonstrations", json=body, idempotency_key=idempotency_key).json()

    def create_primitive(self, body: dict, idempotency_key: str) -> dict:
        return self._call("POST", "/v1/primitives", json=body, idempotency_key=idempotency_key).json()

    def create_version(self, name: str, body: dict, idempotency_key: str) -> dict:
        return self._call("POST", f"/v1/primitives/{name}/versions", json=body,
                          idempotency_key=idempotency_key).json()
