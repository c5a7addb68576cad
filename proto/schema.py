"""Field specifications and validation of message payloads (DESIGN §4).

Message fields are annotated with plain Python types; arrays carry an :class:`Array`
spec through ``typing.Annotated``. :func:`field_checker` compiles, once per message type
and field, a check that raises :class:`proto.DecodeError` with the field's name on any
mismatch.
"""

from __future__ import annotations

import math
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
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
    numpy_dtype: np.dtype = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "numpy_dtype", np.dtype(self.dtype))

    def check(self, name: str, value: Any) -> np.ndarray:
        if not isinstance(value, np.ndarray):
            raise DecodeError(f"field {name!r}: expected an array, got {type(value).__name__}")
        if value.dtype != self.numpy_dtype:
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


Checker = Callable[[Any], Any]
"""Validates one field value; returns it (ints widened to float) or raises DecodeError."""


def field_checker(name: str, annotation: Any) -> Checker:
    """Compile the check of one field from its annotation (done once per message type)."""
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        spec = next(e for e in typing.get_args(annotation)[1:] if isinstance(e, Array))
        return lambda value: spec.check(name, value)
    if origin in (Union, types.UnionType):
        (inner,) = [a for a in typing.get_args(annotation) if a is not type(None)]
        check_inner = field_checker(name, inner)
        return lambda value: None if value is None else check_inner(value)
    if annotation is bool:
        def check_bool(value: Any) -> bool:
            if not isinstance(value, bool):
                raise DecodeError(f"field {name!r}: expected bool, got {type(value).__name__}")
            return value
        return check_bool
    if annotation is int:
        def check_int(value: Any) -> int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise DecodeError(f"field {name!r}: expected int, got {type(value).__name__}")
            if not -(2**63) <= value < 2**63:
                raise DecodeError(f"field {name!r}: integer out of int64 range")
            return value
        return check_int
    if annotation is float:
        def check_float(value: Any) -> float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise DecodeError(f"field {name!r}: expected float, got {type(value).__name__}")
            if not math.isfinite(value):
                raise DecodeError(f"field {name!r}: NaN or Inf")
            return float(value)
        return check_float
    if annotation is str:
        def check_str(value: Any) -> str:
            if not isinstance(value, str):
                raise DecodeError(f"field {name!r}: expected str, got {type(value).__name__}")
            if len(value) > MAX_STRING:
                raise DecodeError(f"field {name!r}: string longer than {MAX_STRING}")
            return value
        return check_str
    if origin is list:
        (item_type,) = typing.get_args(annotation)
        check_item = field_checker(f"{name}[]", item_type)

        def check_list(value: Any) -> list:
            if not isinstance(value, list):
                raise DecodeError(f"field {name!r}: expected a list, got {type(value).__name__}")
            if len(value) > MAX_LIST:
                raise DecodeError(f"field {name!r}: list longer than {MAX_LIST}")
            return [check_item(item) for item in value]
        return check_list
    if annotation is dict or origin is dict:
        def check_map(value: Any) -> dict:
            if not isinstance(value, dict):
                raise DecodeError(f"field {name!r}: expected a map, got {type(value).__name__}")
            check_plain(name, value)
            return value
        return check_map
    raise TypeError(f"unsupported field annotation {annotation!r} for {name!r}")
