"""Errors raised by the wire contract."""


class DecodeError(ValueError):
    """A message could not be decoded or failed validation (DESIGN §4).

    Raised for malformed msgpack, an unknown type or schema version, missing or extra
    fields, wrong field types, wrong array dtype or shape, non-finite numbers where they
    are not allowed and payloads over the size limits.
    """
