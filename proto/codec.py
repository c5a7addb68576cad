"""msgpack codec with numpy arrays as an ext type (DESIGN §4).

An array travels as msgpack ext type ``EXT_NDARRAY`` whose data is itself a msgpack
array ``[dtype, shape, raw bytes]`` (C order, little endian).
"""

from __future__ import annotations

import threading
from typing import Any

import msgpack
import numpy as np

from proto.errors import DecodeError

EXT_NDARRAY = 1
MAX_MESSAGE_BYTES = 16 * 1024 * 1024
"""Largest encoded message accepted (a 640×480 RGB frame is 0.9 MiB)."""

ALLOWED_DTYPES = frozenset({"bool", "uint8", "uint16", "int32", "int64", "float32", "float64"})
_WIRE_NAMES = {np.dtype(name): name for name in ALLOWED_DTYPES}
"""Native-order dtype → wire name (a dict lookup instead of the slow ``dtype.name``)."""


def _default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        dtype = obj.dtype.newbyteorder("<") if obj.dtype.byteorder == ">" else obj.dtype
        wire_name = _WIRE_NAMES.get(dtype.newbyteorder("="))
        if wire_name is None:
            raise TypeError(f"array dtype {obj.dtype} cannot be sent; allowed: {sorted(ALLOWED_DTYPES)}")
        data = np.ascontiguousarray(obj, dtype=dtype)
        inner = _packers().array.pack([wire_name, list(data.shape), data.tobytes()])
        return msgpack.ExtType(EXT_NDARRAY, inner)
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot encode {type(obj).__name__}")


def _ext_hook(code: int, data: bytes) -> Any:
    if code != EXT_NDARRAY:
        raise DecodeError(f"unknown msgpack ext type {code}")
    try:
        dtype_name, shape, raw = msgpack.unpackb(data, raw=False)
    except (ValueError, TypeError, msgpack.UnpackException) as exc:
        raise DecodeError(f"malformed array ext: {exc}") from exc
    if not isinstance(dtype_name, str) or dtype_name not in ALLOWED_DTYPES:
        raise DecodeError(f"array dtype {dtype_name!r} not allowed")
    if not isinstance(shape, list) or not all(isinstance(n, int) and n >= 0 for n in shape):
        raise DecodeError(f"malformed array shape {shape!r}")
    if not isinstance(raw, bytes):
        raise DecodeError("array data is not bytes")
    dtype = np.dtype(dtype_name).newbyteorder("<")
    expected = dtype.itemsize * int(np.prod(shape, dtype=np.int64))
    if expected != len(raw):
        raise DecodeError(f"array of shape {shape} and dtype {dtype_name} needs {expected} bytes, got {len(raw)}")
    return np.frombuffer(raw, dtype=dtype).reshape(shape).astype(dtype.newbyteorder("="))


class _Packers(threading.local):
    """Per-thread packers: a reused ``msgpack.Packer`` keeps its buffer, which makes
    packing a 1 MB image ~20× faster than ``msgpack.packb`` (no regrowth per call)."""

    def __init__(self) -> None:
        self.message = msgpack.Packer(default=_default, use_bin_type=True)
        self.array = msgpack.Packer(use_bin_type=True)


_PACKERS = _Packers()


def _packers() -> _Packers:
    return _PACKERS


def packb(obj: Any) -> bytes:
    """Encode plain data and numpy arrays to msgpack bytes."""
    return _PACKERS.message.pack(obj)


def unpackb(data: bytes) -> Any:
    """Decode msgpack bytes; raise :class:`DecodeError` on anything malformed or oversized."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise DecodeError(f"expected bytes, got {type(data).__name__}")
    if len(data) > MAX_MESSAGE_BYTES:
        raise DecodeError(f"message of {len(data)} bytes exceeds the {MAX_MESSAGE_BYTES} byte limit")
    try:
        return msgpack.unpackb(
            data,
            raw=False,
            ext_hook=_ext_hook,
            strict_map_key=True,
            max_bin_len=MAX_MESSAGE_BYTES,
            max_str_len=1024 * 1024,
            max_array_len=1_000_000,
            max_map_len=100_000,
        )
    except DecodeError:
        raise
    except (ValueError, TypeError, msgpack.UnpackException, RecursionError) as exc:
        raise DecodeError(f"malformed msgpack: {exc}") from exc
