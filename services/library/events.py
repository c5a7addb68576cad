"""Where committed changes go after the commit: a LibraryEvent per audit entry."""

from __future__ import annotations

from typing import Any, Protocol


class EventSink(Protocol):
    def publish(self, entries: list[dict[str, Any]]) -> None:
        """Announce committed audit entries (dicts of ``store.audit_out``); must not raise."""


class NoEvents:
    """The sink of a library started without a Zenoh bus (events are then only in /v1/events)."""

    def publish(self, entries: list[dict[str, Any]]) -> None:
        return None
