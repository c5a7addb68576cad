"""Property-based tests: random and mutated bytes only ever raise DecodeError."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from proto import DecodeError, decode_any, message_types
from tests.support.messages import all_examples

VALID = [m.encode() for m in all_examples(seed=3)]
SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _decode_all_ways(data: bytes) -> None:
    try:
        decode_any(data)
    except DecodeError:
        pass
    for message_type in message_types().values():
        try:
            message_type.decode(data)
        except DecodeError:
            pass


@SETTINGS
@given(st.binary(max_size=512))
def test_random_bytes_only_raise_decode_error(data):
    _decode_all_ways(data)


@SETTINGS
@given(
    st.sampled_from(VALID),
    st.lists(st.tuples(st.integers(min_value=0), st.integers(min_value=0, max_value=255)), min_size=1, max_size=8),
)
def test_mutated_messages_only_raise_decode_error(data, flips):
    mutated = bytearray(data)
    for position, value in flips:
        mutated[position % len(mutated)] = value
    _decode_all_ways(bytes(mutated))


@SETTINGS
@given(st.sampled_from(VALID), st.integers(min_value=0))
def test_truncated_messages_only_raise_decode_error(data, cut):
    _decode_all_ways(data[: cut % len(data)])


plain = st.recursive(
    st.none() | st.booleans() | st.integers(min_value=-(2**63), max_value=2**64 - 1) | st.floats() | st.text(max_size=10) | st.binary(max_size=10),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=5), children, max_size=4),
    max_leaves=20,
)


@SETTINGS
@given(st.sampled_from(sorted(message_types())), st.dictionaries(st.text(max_size=12), plain, max_size=8))
def test_random_maps_with_a_valid_type_only_raise_decode_error(type_name, body):
    from proto import codec

    body = dict(body, type=type_name, v=1)
    _decode_all_ways(codec.packb(body))
