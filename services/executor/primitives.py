"""Grasp primitives from the library, cached (DESIGN §5 executor).

A request names a primitive as ``NAME``, ``NAME@ALIAS`` or ``NAME@VERSION`` (default alias
``latest``), or just a grasp type, for which the newest primitive of that type is taken. Versions
are fetched over HTTP with the learner's :class:`services.library.client.LibraryClient`
(one client for the whole project) and kept in a cache; ``gc/library/events`` drop the cached
alias resolutions of a primitive so the next request sees the change. When the library cannot be
reached, a cached version is used (and said so); without one the request is refused with the
reason.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from proto import LibraryEvent
from services.executor.controller import Primitive
from services.library.client import LibraryClient, LibraryError, LibraryUnavailable


class PrimitiveUnavailable(Exception):
    """No usable primitive for a request; the message is the reason."""


@dataclass(frozen=True)
class Fetched:
    primitive: Primitive
    reference: str
    """``NAME@VERSION`` of what is used."""
    from_cache: bool


def parse_reference(text: str) -> tuple[str, str]:
    """``NAME[@ALIAS|@VERSION]`` → (name, ref), ref defaulting to ``latest``."""
    name, _, ref = text.strip().partition("@")
    if not name or (_ and not ref):
        raise PrimitiveUnavailable(f"bad primitive reference {text!r}: expected NAME[@ALIAS|@VERSION]")
    return name, ref or "latest"


class PrimitiveSource:
    """Library-backed primitive lookup with a version cache (thread-safe)."""

    def __init__(self, client: LibraryClient):
        self.client = client
        self._lock = threading.Lock()
        self._versions: dict[tuple[str, int], Primitive] = {}
        self._resolved: dict[tuple[str, str], int] = {}
        self._by_type: dict[str, str] = {}

    def on_event(self, event: LibraryEvent, _key: str = "") -> None:
        """A library change: forget how this primitive's aliases (and the type index) resolved."""
        with self._lock:
            for key in [k for k in self._resolved if k[0] == event.primitive]:
                del self._resolved[key]
            self._by_type.clear()

    def for_type(self, grasp_type: str) -> Fetched:
        """The newest primitive of ``grasp_type`` (its ``latest`` version)."""
        try:
            items = self.client.primitives()
        except LibraryUnavailable as exc:
            with self._lock:
                name = self._by_type.get(grasp_type)
            if name is None:
                raise PrimitiveUnavailable(f"the library is unavailable ({exc}) and no {grasp_type} "
                                           "primitive is cached") from exc
            return self.get(name)
        except LibraryError as exc:
            raise PrimitiveUnavailable(f"the library refused the primitive list: {exc}") from exc
        matching = [p for p in items if p.get("grasp_type") == grasp_type and p.get("latest_version")]
        if not matching:
            raise PrimitiveUnavailable(f"the library has no primitive of grasp type {grasp_type!r}")
        newest = max(matching, key=lambda p: (str(p.get("updated_at", "")), p["name"]))
        with self._lock:
            self._by_type[grasp_type] = newest["name"]
        return self.get(newest["name"])

    def get(self, reference: str) -> Fetched:
        """The primitive ``NAME[@ALIAS|@VERSION]`` (from the cache when the library is down)."""
        name, ref = parse_reference(reference)
        try:
            version = self.client.version(name, ref)
        except LibraryUnavailable as exc:
            return self._cached(name, ref, exc)
        except LibraryError as exc:
            raise PrimitiveUnavailable(f"the library refused {name}@{ref}: {exc}") from exc
        if version is None:
            raise PrimitiveUnavailable(f"the library has no primitive {name}@{ref}")
        number = int(version["number"])
        try:
            primitive = Primitive.from_payload(name, version["payload"])
        except ValueError as exc:
            raise PrimitiveUnavailable(str(exc)) from exc
        with self._lock:
            self._versions[(name, number)] = primitive
            self._resolved[(name, ref)] = number
        return Fetched(primitive, f"{name}@{number}", from_cache=False)

    def _cached(self, name: str, ref: str, exc: Exception) -> Fetched:
        with self._lock:
            number = int(ref) if ref.isdigit() else self._resolved.get((name, ref))
            primitive = None if number is None else self._versions.get((name, number))
        if primitive is None:
            raise PrimitiveUnavailable(f"the library is unavailable ({exc}) and {name}@{ref} is not cached") from exc
        return Fetched(primitive, f"{name}@{number}", from_cache=True)
