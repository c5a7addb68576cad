"""One valid example of every registered message type, built from the type's annotations."""

from __future__ import annotations

import dataclasses
import typing

import numpy as np

from proto import Message, message_types
from proto.schema import Array

OVERRIDES: dict[str, dict] = {
    "GraspRequest": {"request_id": "r1", "object_id": "cylinder_medium", "grasp_type": "tripod", "primitive": ""},
    "SimDemonstrate": {"grasp_type": "tripod", "object_id": "cylinder_medium"},
    "GtImagePoints": {},
}


def _value(name: str, annotation, rng: np.random.Generator, length: int):
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        _, spec = typing.get_args(annotation)
        assert isinstance(spec, Array)
        shape = tuple(length if n is None else n for n in spec.shape)
        if spec.dtype == "bool":
            return rng.random(shape) > 0.5
        if spec.dtype == "uint8":
            return rng.integers(0, 256, shape, dtype=np.uint8)
        return rng.normal(size=shape).astype(spec.dtype)
    if annotation is bool:
        return bool(rng.random() > 0.5)
    if annotation is int:
        return int(rng.integers(0, 1000))
    if annotation is float:
        return float(rng.normal())
    if annotation is str:
        return ""
    if origin is list:
        return [f"{name}_{i}" for i in range(length)]
    if annotation is dict:
        return {"note": "example", "values": [1, 2.5, "x"], "nested": {"ok": True}}
    raise TypeError(annotation)


def example(message_type: type[Message], seed: int = 0, length: int = 3) -> Message:
    """A valid instance of ``message_type`` with random content of the right shapes."""
    rng = np.random.default_rng(seed)
    hints = typing.get_type_hints(message_type, include_extras=True)
    defaults = message_type()
    values = {}
    for f in dataclasses.fields(message_type):
        if f.name in ("stamp_ns", "seq"):
            values[f.name] = int(rng.integers(0, 2**40))
        elif hints[f.name] is str:
            values[f.name] = getattr(defaults, f.name)
        else:
            values[f.name] = _value(f.name, hints[f.name], rng, length)
    values.update(OVERRIDES.get(message_type.TYPE, {}))
    if message_type.TYPE == "CameraFrame":
        values["image"] = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    if message_type.TYPE == "SimDemonstrate":
        values.update(speed=1.0, hand_scale=1.0)
    if message_type.TYPE == "SimInjectErrors":
        values.update({k: abs(v) for k, v in values.items() if isinstance(v, float)})
    if message_type.TYPE in ("SimSpawn", "GtObjects"):
        values["object_ids"] = ["a", "b", "c"]
    message = message_type(**values)
    return message.validate()


def all_examples(seed: int = 0) -> list[Message]:
    return [example(t, seed) for t in message_types().values()]
