"""Core statements compiled once per dialect and run on the DBAPI cursor (the hot write path).

``Connection.execute`` of a cached Core statement still costs about 110 µs of CPU (cache
lookup, execution context, event dispatch, result wrapping) against about 15 µs for the
driver's own ``cursor.execute``; a new version runs six statements in the group-commit
writer, whose time every queued request waits for. ``Prepared`` compiles a statement with
the engine's dialect once, keeps the column types' bind processors (so UTC datetimes and
JSON are stored exactly as SQLAlchemy stores them) and runs it on the connection's DBAPI
cursor inside the current transaction.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from sqlalchemy import Connection, Dialect
from sqlalchemy.sql import ClauseElement


_REQUIRED = object()


class Prepared:
    """``statement`` compiled for ``dialect``; ``keys`` are the columns an INSERT sets."""

    def __init__(self, statement: ClauseElement, dialect: Dialect, keys: Sequence[str] | None = None) -> None:
        compiled = statement.compile(dialect=dialect, column_keys=list(keys) if keys is not None else None)
        self.sql = compiled.string
        self._positional = compiled.positional
        order = list(compiled.positiontup or ()) if compiled.positional else list(compiled.binds)
        self._binds: list[tuple[str, Callable[[Any], Any] | None, Any]] = []
        """Per parameter, in the driver's order: bind name, type processor, default (literals of the statement)."""
        for name in order:
            bp = compiled.binds[name]
            processor = bp.type.dialect_impl(dialect).bind_processor(dialect)
            self._binds.append((name, processor, _REQUIRED if bp.required else bp.effective_value))

    def parameters(self, values: dict[str, Any]) -> tuple[Any, ...] | dict[str, Any]:
        """The driver's parameters for ``values`` (bind name → Python value), processed by type."""
        processed = []
        for name, processor, default in self._binds:
            value = values.get(name, default)
            if value is _REQUIRED:
                raise KeyError(f"no value for bind parameter {name!r} of {self.sql!r}")
            processed.append(value if processor is None or value is None else processor(value))
        if self._positional:
            return tuple(processed)
        return {name: value for (name, _, _), value in zip(self._binds, processed)}

    def execute(self, conn: Connection | Any, values: dict[str, Any]) -> Any:
        """Run on the DBAPI connection of ``conn`` (a Connection, in its transaction, or a pooled
        DBAPI connection); returns the DBAPI cursor."""
        dbapi = conn.connection.dbapi_connection if isinstance(conn, Connection) else conn
        cursor = dbapi.cursor()
        cursor.execute(self.sql, self.parameters(values))
        return cursor

    def one_or_none(self, conn: Connection | Any, values: dict[str, Any]) -> tuple[Any, ...] | None:
        cursor = self.execute(conn, values)
        try:
            return cursor.fetchone()
        finally:
            cursor.close()

    def scalar(self, conn: Connection | Any, values: dict[str, Any]) -> Any:
        """The first column of the first row (an INSERT's ``RETURNING id``)."""
        row = self.one_or_none(conn, values)
        if row is None:
            raise LookupError(f"{self.sql!r} returned no row")
        return row[0]

    def run(self, conn: Connection, values: dict[str, Any]) -> None:
        self.execute(conn, values).close()


class PreparedSet:
    """Prepared statements of one kind, compiled lazily for each dialect they meet."""

    def __init__(self, build: Callable[[Dialect], dict[str, Prepared]]) -> None:
        self._build = build
        self._by_dialect: dict[str, dict[str, Prepared]] = {}

    def for_dialect(self, dialect: Dialect) -> dict[str, Prepared]:
        key = f"{dialect.name}+{dialect.driver}"
        statements = self._by_dialect.get(key)
        if statements is None:
            statements = self._by_dialect[key] = self._build(dialect)
        return statements
