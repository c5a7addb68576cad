"""Round trips and validation of every message type of the wire contract."""

from __future__ import annotations

import numpy as np
import pytest

import proto
from proto import CameraFrame, DecodeError, JointState, codec, decode_any, message_types
from tests.support.messages import all_examples, example

TYPES = sorted(message_types())


def test_every_design_message_type_exists():
    wanted = {
        "Clock", "CameraFrame", "JointState", "JointCommand", "Wrench", "Tactile", "Imu", "HandTrack",
        "FingertipTrack", "ObjectTrack", "MarkerTrack", "LearnerEvent", "LibraryEvent", "GraspRequest",
        "GraspResult", "ExecutorStatus", "SimReset", "SimSpawn", "SimDemonstrate", "SimInjectErrors", "SimReply",
    }
    assert wanted <= set(TYPES)


@pytest.mark.parametrize("type_name", TYPES)
def test_round_trip(type_name):
    message = example(message_types()[type_name], seed=1)
    data = message.encode()
    decoded = type(message).decode(data)
    assert decoded == message
    assert decode_any(data) == message
    envelope = codec.unpackb(data)
    assert envelope["v"] == message.VERSION and envelope["type"] == type_name
    assert {"stamp_ns", "seq", "frame"} <= set(envelope)


def test_full_size_image_round_trip():
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    frame = CameraFrame(eye="right", kind="foveal", image=image, K=np.eye(3), T_base_cam=np.eye(4), stamp_ns=7)
    decoded = CameraFrame.decode(frame.encode())
    assert decoded.image.dtype == np.uint8 and decoded.image.shape == (480, 640, 3)
    assert np.array_equal(decoded.image, image)
    decoded.image[0, 0] = 0  # decoded arrays are writable copies


def test_empty_arrays_round_trip():
    message = JointState(names=[], position=np.zeros(0), velocity=np.zeros(0), effort=np.zeros(0))
    assert JointState.decode(message.encode()) == message
    track = proto.ObjectTrack()
    assert proto.ObjectTrack.decode(track.encode()).center.shape == (0, 3)


def _tampered(message, **changes) -> bytes:
    body = message.to_dict()
    body.update(changes)
    return codec.packb(body)


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"type": "Wrench"}, "expected message type"),
        ({"v": 99}, "schema version"),
        ({"position": np.zeros(2, np.float32)}, "dtype"),
        ({"position": np.zeros((2, 1))}, "shape"),
        ({"position": np.array([np.nan, 0.0])}, "NaN"),
        ({"position": np.array([np.inf, 0.0])}, "NaN"),
        ({"names": ["a", 3]}, "expected str"),
        ({"names": ["a"]}, "names but an array"),
        ({"stamp_ns": -1}, "negative"),
        ({"stamp_ns": 1.5}, "expected int"),
        ({"surprise": 1}, "unknown fields"),
    ],
)
def test_invalid_fields_raise_decode_error(changes, match):
    message = JointState(names=["a", "b"], position=np.zeros(2), velocity=np.zeros(2), effort=np.zeros(2))
    with pytest.raises(DecodeError, match=match):
        JointState.decode(_tampered(message, **changes))


def test_missing_field_raises():
    body = JointState().to_dict()
    del body["effort"]
    with pytest.raises(DecodeError, match="missing fields"):
        JointState.decode(codec.packb(body))


def test_oversize_payload_raises():
    with pytest.raises(DecodeError, match="limit"):
        codec.unpackb(b"\x00" * (codec.MAX_MESSAGE_BYTES + 1))


def test_unknown_type_and_non_map_raise():
    with pytest.raises(DecodeError, match="unknown message type"):
        decode_any(codec.packb({"type": "Nope", "v": 1}))
    with pytest.raises(DecodeError, match="unknown message type"):
        decode_any(codec.packb({"type": ["list"], "v": 1}))
    with pytest.raises(DecodeError, match="is a map"):
        decode_any(codec.packb([1, 2, 3]))


def test_encode_refuses_invalid_message():
    with pytest.raises(DecodeError, match="NaN"):
        proto.Wrench(force=np.array([np.nan, 0, 0])).encode()
    with pytest.raises(DecodeError, match="exactly one"):
        proto.GraspRequest(request_id="r", object_id="o").encode()


def test_examples_cover_every_type():
    assert {m.TYPE for m in all_examples()} == set(TYPES)
