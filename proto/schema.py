"""Field specifications and validation of message payloads (DESIGN §4).

Message fields are annotated with plain Python types; arrays carry an :class:`Array`
spec through ``typing.Annotated``. :func:`check_field` validates one value against its
annotation and raises :class:`proto.DecodeError` with the field's name on any mismatch.
"""

from __future__ import annotations

import math
import types
import typing
from dataclasses import dataclass
from typing import Any, Union

import numpy as np

from proto.errors import DecodeError

MAX_STRING = 64 * 1024
MAX_LIST = 4096
MAX_PLAIN_DEPTH = 8
MAX_PLAIN_ITEMS = 10_000
MAX_ARRAY_ELEMENTS = 4096 * 4096 * 4


@dataclass(frozen=True)
class Array:
    """Spec of an array field: dtype, shape (``None`` = any length) and finiteness."""

    dtype: str
    shape: tuple[int | None, ...]
    finite: bool = True
    max_elements: int = MAX_ARRAY_ELEMENTS

    def check(self, name: str, value: Any) -> np.ndarray:
        if not isinstance(value, np.ndarray):
            raise DecodeError(f"field {name!r}: expected an array, got {type(value).__name__}")
        if value.dtype != np.dtype(self.dtype):
            raise DecodeError(f"field {name!r}: expected dtype {self.dtype}, got {value.dtype}")
        if value.ndim != len(self.shape) or any(
            want is not None and want != got for want, got in zip(self.shape, value.shape)
        ):
            raise DecodeError(f"field {name!r}: expected shape {_shape_text(self.shape)}, got {value.shape}")
        if value.size > self.max_elements:
            raise DecodeError(f"field {name!r}: {value.size} elements exceed the limit of {self.max_elements}")
        if self.finite and value.dtype.kind == "f" and not np.isfinite(value).all():
            raise DecodeError(f"field {name!r}: contains NaN or Inf")
        return value


def _shape_text(shape: tuple[int | None, ...]) -> str:
    return "(" + ", ".join("N" if n is None else str(n) for n in shape) + ")"


def check_plain(name: str, value: Any, depth: int = 0) -> None:
    """Check JSON-like data: str keys, finite numbers, bounded depth and size."""
    if depth > MAX_PLAIN_DEPTH:
        raise DecodeError(f"field {name!r}: nested deeper than {MAX_PLAIN_DEPTH}")
    if value is None or isinstance(value, (bool, int)):
        return
    if isinstance(value, float):
        if not math.isfinite(value):
            raise DecodeError(f"field {name!r}: contains NaN or Inf")
        return
    if isinstance(value, str):
        if len(value) > MAX_STRING:
            raise DecodeError(f"field {name!r}: string longer than {MAX_STRING}")
        return
    if isinstance(value, list):
        if len(value) > MAX_PLAIN_ITEMS:
            raise DecodeError(f"field {name!r}: list longer than {MAX_PLAIN_ITEMS}")
        for item in value:
            check_plain(name, item, depth + 1)
        return
    if isinstance(value, dict):
        if len(value) > MAX_PLAIN_ITEMS:
            raise DecodeError(f"field {name!r}: map larger than {MAX_PLAIN_ITEMS}")
        for key, item in value.items():
            if not isinstance(key, str):
                raise DecodeError(f"field {name!r}: map keys must be strings")
            check_plain(f"{name}.{key}", item, depth + 1)
        return
    raise DecodeError(f"field {name!r}: {type(value).__name__} is not plain data")


def check_field(name: str, annotation: Any, value: Any) -> Any:
    """Validate ``value`` against a field annotation; return it (ints widened to float)."""
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        base, *extras = typing.get_args(annotation)
        spec = next(e for e in extras if isinstance(e, Array))
        return spec.check(name, value)
    if origin in (Union, types.UnionType):
        args = typing.get_args(annotation)
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return check_field(name, inner, value)
    if annotation is bool:
        if not isinstance(value, bool):
            raise DecodeError(f"field {name!r}: expected bool, got {type(value).__name__}")
        return value
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise DecodeError(f"field {name!r}: expected int, got {type(value).__name__}")
        if not -(2**63) <= value < 2**63:
            raise DecodeError(f"field {name!r}: integer out of int64 range")
        return value
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise DecodeError(f"field {name!r}: expected float, got {type(value).__name__}")
        if not math.isfinite(value):
            raise DecodeError(f"field {name!r}: NaN or Inf")
        return float(value)
    if annotation is str:
        if not isinstance(value, str):
            raise DecodeError(f"field {name!r}: expected str, got {type(value).__name__}")
        if len(value) > MAX_STRING:
            raise DecodeError(f"field {name!r}: string longer than {MAX_STRING}")
        return value
    if origin is list:
        (item_type,) = typing.get_args(annotation)
        if not isinstance(value, list):
            raise DecodeError(f"field {name!r}: expected a list, got {type(value).__name__}")
        if len(value) > MAX_LIST:
            raise DecodeError(f"field {name!r}: list longer than {MAX_LIST}")
        return [check_field(f"{name}[{i}]", item_type, item) for i, item in enumerate(value)]
    if annotation is dict or origin is dict:
        if not isinstance(value, dict):
            raise DecodeError(f"field {name!r}: expected a map, got {type(value).__name__}")
        check_plain(name, value)
        return value
    raise TypeError(f"unsupported field annotation {annotation!r} for {name!r}")
