"""The message envelope and its encode/decode (DESIGN §4).

Every message is a msgpack map with the envelope fields ``v`` (schema version),
``type``, ``stamp_ns`` (simulation time), ``seq`` and ``frame`` plus its payload
fields. Subclasses of :class:`Message` declare their payload as dataclass fields.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any, ClassVar, Self

import numpy as np

from proto import codec
from proto.errors import DecodeError
from proto.schema import Checker, field_checker

ENVELOPE = ("v", "type", "stamp_ns", "seq", "frame")

_REGISTRY: dict[str, type["Message"]] = {}


@dataclasses.dataclass(kw_only=True, eq=False)
class Message:
    """Base of every wire message.

    ``stamp_ns`` is simulation time in nanoseconds, ``seq`` the publisher's running
    count and ``frame`` the coordinate frame of the payload's geometry.
    """

    TYPE: ClassVar[str] = ""
    VERSION: ClassVar[int] = 1

    stamp_ns: int = 0
    seq: int = 0
    frame: str = ""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.TYPE:
            if cls.TYPE in _REGISTRY:
                raise TypeError(f"message type {cls.TYPE!r} declared twice")
            _REGISTRY[cls.TYPE] = cls

    @classmethod
    def _checkers(cls) -> tuple[tuple[str, Checker], ...]:
        """One compiled check per field, built from the annotations on first use."""
        checkers = cls.__dict__.get("_checkers_cache")
        if checkers is None:
            hints = typing.get_type_hints(cls, include_extras=True)
            checkers = tuple((f.name, field_checker(f.name, hints[f.name])) for f in dataclasses.fields(cls))
            cls._checkers_cache = checkers
        return checkers

    def check(self) -> None:
        """Cross-field consistency checks; subclasses raise :class:`DecodeError`."""

    def validate(self) -> Self:
        """Validate every field against its annotation and run :meth:`check`."""
        for name, check in self._checkers():
            setattr(self, name, check(getattr(self, name)))
        if self.stamp_ns < 0 or self.seq < 0:
            raise DecodeError("stamp_ns and seq must not be negative")
        self.check()
        return self

    def to_dict(self) -> dict[str, Any]:
        """The message as the msgpack map it travels as."""
        body = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return {"v": self.VERSION, "type": self.TYPE, **body}

    def encode(self) -> bytes:
        """Validate and encode to msgpack bytes; raise :class:`DecodeError` if invalid."""
        self.validate()
        data = codec.packb(self.to_dict())
        if len(data) > codec.MAX_MESSAGE_BYTES:
            raise DecodeError(f"{self.TYPE} of {len(data)} bytes exceeds the message size limit")
        return data

    @classmethod
    def from_dict(cls, obj: Any) -> Self:
        if not isinstance(obj, dict):
            raise DecodeError(f"a message is a map, got {type(obj).__name__}")
        if obj.get("type") != cls.TYPE:
            raise DecodeError(f"expected message type {cls.TYPE!r}, got {obj.get('type')!r}")
        if obj.get("v") != cls.VERSION:
            raise DecodeError(f"{cls.TYPE}: schema version {obj.get('v')!r} not supported (expected {cls.VERSION})")
        names = [f.name for f in dataclasses.fields(cls)]
        given = set(obj) - {"v", "type"}
        missing = [n for n in names if n not in given]
        extra = sorted(str(k) for k in given - set(names))
        if missing:
            raise DecodeError(f"{cls.TYPE}: missing fields {missing}")
        if extra:
            raise DecodeError(f"{cls.TYPE}: unknown fields {extra}")
        message = cls.__new__(cls)
        for name in names:
            setattr(message, name, obj[name])
        return message.validate()

    @classmethod
    def decode(cls, data: bytes) -> Self:
        """Decode and validate bytes as this message type; raise :class:`DecodeError`."""
        return cls.from_dict(codec.unpackb(data))

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return all(
            np.array_equal(a, b) if isinstance(a, np.ndarray) or isinstance(b, np.ndarray) else a == b
            for a, b in ((getattr(self, f.name), getattr(other, f.name)) for f in dataclasses.fields(self))
        )


def message_types() -> dict[str, type[Message]]:
    """Every registered message type by its ``type`` name."""
    return dict(_REGISTRY)


def decode_any(data: bytes) -> Message:
    """Decode bytes as whichever registered message type they name."""
    obj = codec.unpackb(data)
    if not isinstance(obj, dict):
        raise DecodeError(f"a message is a map, got {type(obj).__name__}")
    type_name = obj.get("type")
    cls = _REGISTRY.get(type_name) if isinstance(type_name, str) else None
    if cls is None:
        raise DecodeError(f"unknown message type {obj.get('type')!r}")
    return cls.from_dict(obj)
