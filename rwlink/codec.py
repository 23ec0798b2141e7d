"""Binary encoding (msgpack via msgspec) and validated decoding."""

from __future__ import annotations

from typing import Generic, TypeVar

import msgspec

from rwlink.errors import DecodeError

T = TypeVar("T")

_encoder = msgspec.msgpack.Encoder()


def encode(msg: msgspec.Struct) -> bytes:
    """Encode a schema instance to its compact binary form."""
    return _encoder.encode(msg)


class Codec(Generic[T]):
    """Decoder for one schema; anything else raises DecodeError (never another exception)."""

    def __init__(self, schema: type[T]) -> None:
        self.schema = schema
        self._dec = msgspec.msgpack.Decoder(schema)

    def decode(self, payload: bytes) -> T:
        try:
            return self._dec.decode(payload)
        except (msgspec.DecodeError, msgspec.ValidationError, ValueError, TypeError) as e:
            # ValueError/TypeError: raised by __post_init__ checks.
            raise DecodeError(f"{self.schema.__name__}: {e}") from None
        except RecursionError:
            raise DecodeError(f"{self.schema.__name__}: payload nested too deeply") from None
