"""JSON in and out: strict parsing (RFC 8259, no NaN/Infinity, no duplicate keys) and fast dumping."""

from __future__ import annotations

import datetime as dt
import json
from typing import Any

from fastapi.responses import JSONResponse


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def _no_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    result = dict(pairs)
    if len(result) != len(pairs):
        seen: set[str] = set()
        duplicate = next(k for k, _ in pairs if k in seen or seen.add(k))
        raise ValueError(f"duplicate object key {duplicate!r}")
    return result


def strict_loads(body: bytes) -> Any:
    """Parse RFC 8259 JSON: NaN, Infinity and duplicate keys are errors (json.JSONDecodeError)."""
    text = body.decode("utf-8", errors="strict") if isinstance(body, bytes) else body
    try:
        return json.loads(text, parse_constant=_reject_constant, object_pairs_hook=_no_duplicate_keys)
    except json.JSONDecodeError:
        raise
    except (ValueError, RecursionError) as exc:
        raise json.JSONDecodeError(str(exc), text, 0) from None


def _default(value: Any) -> Any:
    if isinstance(value, dt.datetime):
        return value.isoformat()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def dumps(value: Any) -> str:
    """Compact JSON; datetimes as ISO 8601; NaN/Infinity refused (ValueError)."""
    return json.dumps(value, ensure_ascii=False, allow_nan=False, separators=(",", ":"), default=_default)


class LibraryJSONResponse(JSONResponse):
    """JSONResponse rendered by :func:`dumps` (the C encoder; no jsonable_encoder pass)."""

    def render(self, content: Any) -> bytes:
        return dumps(content).encode()
