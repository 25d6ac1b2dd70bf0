"""Opening MCAP logs for reading (with the magic checked), creating outputs, decoding messages.

The protobuf decoders come from the schemas stored in the file (mcap-protobuf-support).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import IO, Any

from mcap.opcode import Opcode
from mcap.records import Channel, Schema
from mcap.stream_reader import MAGIC_SIZE
from mcap_protobuf.decoder import DecoderFactory

from drivers.errors import LogError

MCAP_MAGIC = b"\x89MCAP0\r\n"


def open_log(path: str | os.PathLike[str]) -> IO[bytes]:
    p = Path(path)
    try:
        f = open(p, "rb")
    except FileNotFoundError:
        raise LogError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise LogError(f"{p}: is a folder, expected an .mcap file") from None
    except OSError as err:
        raise LogError(f"{p}: cannot open: {err.strerror}") from err
    magic = f.read(MAGIC_SIZE)
    if magic != MCAP_MAGIC:
        f.close()
        what = "empty file" if not magic else "bad magic bytes"
        raise LogError(f"{p}: not an MCAP file ({what})")
    f.seek(0)
    return f


def has_footer(f: IO[bytes]) -> bool:
    """True if the file ends with a footer record and the closing magic."""
    size = f.seek(0, os.SEEK_END)
    tail = 1 + 8 + 20 + MAGIC_SIZE  # footer record + magic
    if size < MAGIC_SIZE + tail:
        f.seek(0)
        return False
    f.seek(size - tail)
    data = f.read(tail)
    f.seek(0)
    return data[-MAGIC_SIZE:] == MCAP_MAGIC and data[0] == Opcode.FOOTER


def _corrupt_data_errors() -> tuple[type[BaseException], ...]:
    """What reading a corrupted chunk or message can raise: mcap's own errors, struct and value
    errors, the decompressors' (zstd; lz4 raises RuntimeError) and protobuf's DecodeError."""
    import struct

    import zstandard
    from google.protobuf.message import DecodeError
    from mcap.exceptions import McapError

    # KeyError / IndexError: a flipped channel or schema id that names no record; OverflowError /
    # MemoryError: a flipped length field asking for more bytes than exist
    return (
        McapError,
        struct.error,
        ValueError,
        zstandard.ZstdError,
        DecodeError,
        RuntimeError,
        EOFError,
        KeyError,
        IndexError,
        OverflowError,
        MemoryError,
    )


#: Exceptions that mean "the bytes are corrupt" while reading a log; readers turn them into LogError.
CORRUPT_DATA_ERRORS = _corrupt_data_errors()


class Decoders:
    """Protobuf decoders per schema, from the schemas stored in the file."""

    def __init__(self) -> None:
        self._factory = DecoderFactory()
        self._by_channel: dict[int, Callable[[bytes], Any]] = {}

    def decode(self, schema: Schema | None, channel: Channel, data: bytes) -> Any:
        return self.decoder(schema, channel)(data)

    def decoder(self, schema: Schema | None, channel: Channel) -> Callable[[bytes], Any]:
        """The channel's decoder: bytes -> message, a LogError naming the channel if they do not
        decode (one call per message, no lookup: replay decodes some 40 000 CAN frames)."""
        try:
            return self._by_channel[channel.id]
        except KeyError:
            pass
        dec = self._factory.decoder_for(channel.message_encoding, schema)
        if dec is None:
            raise LogError(
                f"channel {channel.topic!r}: no protobuf schema (message encoding "
                f"{channel.message_encoding!r}, schema {schema.name if schema else None!r})"
            )
        schema_name = schema.name if schema else "?"

        def decode(data: bytes, dec: Callable[[bytes], Any] = dec) -> Any:
            try:
                return dec(data)
            except CORRUPT_DATA_ERRORS as err:
                what = f"{type(err).__name__}: {err}"
                raise LogError(
                    f"channel {channel.topic!r}: a message does not decode as {schema_name} ({what})"
                ) from err

        self._by_channel[channel.id] = decode
        return decode


def create_output(dst: str | os.PathLike[str], sources: Iterable[str | os.PathLike[str]]) -> IO[bytes]:
    d = Path(dst)
    for s in sources:
        if d.exists() and Path(s).exists() and os.path.samefile(d, s):
            raise LogError(f"{d}: output would overwrite its input; choose another output path")
    try:
        return open(d, "wb")
    except OSError as err:
        raise LogError(f"{d}: cannot create: {err.strerror}") from err
