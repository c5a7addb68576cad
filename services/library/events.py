"""Committed changes go out as LibraryEvents on ``gc/library/events``, after the commit.

Each event carries the audit id of its change, so a subscriber that missed some (it
started late, the router restarted) catches up from ``GET /v1/events?after=<last id>``.
"""

from __future__ import annotations

from typing import Any, Protocol

from proto import LibraryEvent, bus


class EventSink(Protocol):
    def publish(self, entries: list[dict[str, Any]]) -> None:
        """Announce committed audit entries (dicts as ``store.audit_out`` gives them)."""


class NoEvents:
    """The sink of an app built without a bus (tests of the HTTP layer, the CLI)."""

    def publish(self, entries: list[dict[str, Any]]) -> None:
        return None


def library_event(entry: dict[str, Any]) -> LibraryEvent | None:
    """The LibraryEvent for an audit entry, or None for entries that are not library content (tokens)."""
    target, _, action = entry["action"].partition(".")
    if target not in ("primitive", "version", "alias", "demonstration"):
        return None
    alias = entry["target"].rpartition("/aliases/")[2] if target == "alias" else ""
    digest = entry.get("after_sha256") if target in ("version", "alias") else None
    return LibraryEvent(
        action=action,
        target=target,
        primitive=entry.get("primitive") or "",
        version=entry.get("version") or 0,
        alias=alias,
        audit_id=entry["id"],
        etag=f'"{digest}"' if digest else "",
    )


class ZenohEvents:
    """Publishes on ``gc/library/events`` through the service's typed publisher."""

    def __init__(self, publisher: bus.Publisher[LibraryEvent]) -> None:
        self.publisher = publisher

    def publish(self, entries: list[dict[str, Any]]) -> None:
        for entry in entries:
            event = library_event(entry)
            if event is not None:
                self.publisher.put(event)
