"""Tolerant scan of a possibly damaged MCAP file (killed recorder: no footer, a truncated last
chunk), record by record, stopping cleanly at damage and saying where and why.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterator
from io import BytesIO
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import MAGIC_SIZE, breakup_chunk

from drivers.logread.files import MCAP_MAGIC, open_log

RECORD_HEAD = struct.Struct("<BQ")


class Scan:
    """Walk an MCAP file record by record, stopping cleanly at damage.

    Iterating yields Header, Schema, Channel, Message, Metadata and Attachment
    records in file order (chunk contents expanded; summary-section repeats
    of schemas and channels included).  Afterwards the attributes say how far
    the file was readable and what went wrong.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = str(path)
        self.size_bytes = 0
        self.readable_bytes = 0
        self.complete = False
        self.chunks_read = 0
        self.chunks_damaged = 0
        self.problems: list[str] = []

    def __iter__(self) -> Iterator[Any]:
        f = open_log(self.path)
        with f:
            self.size_bytes = f.seek(0, os.SEEK_END)
            f.seek(MAGIC_SIZE)
            pos = MAGIC_SIZE
            self.readable_bytes = pos
            while True:
                head = f.read(RECORD_HEAD.size)
                if not head:
                    self.problems.append(
                        f"no footer: file ends after the record ending at byte {pos} (recording was interrupted)"
                    )
                    return
                if len(head) < RECORD_HEAD.size:
                    self.problems.append(f"truncated at byte {self.size_bytes}: inside a record header at byte {pos}")
                    return
                opcode, length = RECORD_HEAD.unpack(head)
                available = self.size_bytes - pos - RECORD_HEAD.size
                if length > available:
                    self.problems.append(
                        f"truncated at byte {self.size_bytes}: the {opname(opcode)} record at byte {pos} "
                        f"needs {length} bytes, only {available} are there"
                    )
                    return
                body = f.read(length)
                rec_pos = pos
                pos += RECORD_HEAD.size + length
                try:
                    records = self._parse(opcode, length, body)
                except Exception as err:  # damaged record: report, skip it (its length was sane)
                    if opcode == Opcode.CHUNK:
                        self.chunks_damaged += 1
                    self.problems.append(f"damaged {opname(opcode)} record at byte {rec_pos}: {err}")
                    self.readable_bytes = pos
                    continue
                self.readable_bytes = pos
                for r in records:
                    if isinstance(r, Footer):
                        self.complete = f.read(MAGIC_SIZE) == MCAP_MAGIC
                        if self.complete:  # the closing magic is part of an intact file
                            self.readable_bytes = pos + MAGIC_SIZE
                        else:
                            self.problems.append(f"footer at byte {rec_pos} is not followed by the closing magic")
                        return
                    yield r

    def _parse(self, opcode: int, length: int, body: bytes) -> list[Any]:
        stream = ReadDataStream(BytesIO(body))
        if opcode == Opcode.CHUNK:
            chunk = Chunk.read(stream)
            recs = breakup_chunk(chunk, validate_crc=True)
            self.chunks_read += 1
            return recs
        if opcode == Opcode.MESSAGE:
            return [Message.read(stream, length)]
        if opcode == Opcode.SCHEMA:
            return [Schema.read(stream)]
        if opcode == Opcode.CHANNEL:
            return [Channel.read(stream)]
        if opcode == Opcode.METADATA:
            return [Metadata.read(stream)]
        if opcode == Opcode.ATTACHMENT:
            return [Attachment.read(stream)]
        if opcode == Opcode.HEADER:
            return [Header.read(stream)]
        if opcode == Opcode.FOOTER:
            return [Footer.read(stream)]
        return []  # indexes, statistics, data end, summary offsets, unknown: not needed


def opname(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower().replace("_", " ")
    except ValueError:
        return f"unknown (opcode 0x{opcode:02x})"
