"""`iter_lean`: the messages of some channels of a complete log, decoded, in file order, read the
lean way: the chunks that hold the channels (from the summary's chunk index) are read whole, each
is decompressed once and its Message records are cut out with ``struct.unpack_from`` (mcap's
own reader builds a Python record object per field read, message indexes included: about twice
the time for a CAN channel of 37 000 frames; replay reads every frame of a log, perf --suite
replay shows both).  Only the Message record layout of the
MCAP spec is parsed here (opcode 0x05: channel id u16, sequence u32, log time u64, publish time
u64, data); everything else goes through mcap's reader.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterable, Iterator

from mcap.data_stream import ReadDataStream
from mcap.reader import SeekingReader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, get_chunk_data_stream

from drivers.errors import LogError
from drivers.logread.files import CORRUPT_DATA_ERRORS, Decoders, has_footer, open_log
from drivers.logread.records import LogMessage

_MESSAGE = 0x05
_HEAD = struct.Struct("<BQ")  # opcode, record length
_MSG = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time


def iter_lean(path: str | os.PathLike[str], topics: Iterable[str], *, decode: bool = True) -> Iterator[LogMessage]:
    """Decoded messages of ``topics`` in file order (the caller sorts); complete logs only.
    ``decode=False``: ``message`` is the serialized bytes (the read alone, perf's ceiling)."""
    wanted = set(topics)
    f = open_log(path)
    with f:
        if not has_footer(f):
            raise LogError(f"{path}: damaged log (no footer); run `snorkel-hil log recover {path}` first")
        try:
            summary = SeekingReader(f).get_summary()
            if summary is None:
                raise LogError(f"{path}: no summary section; run `snorkel-hil log check {path}`")
            chans = {cid: c for cid, c in summary.channels.items() if c.topic in wanted}
            decoders = Decoders()
            decoder_of = {
                cid: decoders.decoder(summary.schemas.get(c.schema_id), c) if decode else bytes
                for cid, c in chans.items()
            }
            if summary.chunk_indexes:  # straight to the chunks holding the channels (no index records)
                ids = set(chans)
                chunks = []
                for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
                    if ids & set(ci.message_index_offsets):
                        f.seek(ci.chunk_start_offset + 9)  # past the record's opcode and length
                        chunks.append(Chunk.read(ReadDataStream(f)))
                records: Iterable = chunks
            else:
                f.seek(0)
                records = StreamReader(f, emit_chunks=True).records
            for rec in records:
                if isinstance(rec, Chunk):
                    stream, size = get_chunk_data_stream(rec)
                    buf = stream.read(size)
                    i = 0
                    while i < size:
                        op, length = _HEAD.unpack_from(buf, i)
                        i += 9
                        if op == _MESSAGE:
                            cid, seq, log_t, pub_t = _MSG.unpack_from(buf, i)
                            if cid in chans:
                                yield LogMessage(
                                    chans[cid].topic, "", log_t, pub_t, seq, decoder_of[cid](buf[i + 22 : i + length])
                                )
                        i += length
                elif isinstance(rec, Message) and rec.channel_id in chans:
                    yield LogMessage(
                        chans[rec.channel_id].topic,
                        "",
                        rec.log_time,
                        rec.publish_time,
                        rec.sequence,
                        decoder_of[rec.channel_id](rec.data),
                    )
        except CORRUPT_DATA_ERRORS as err:  # a corrupt chunk (decompression, CRC) or message
            raise LogError(
                f"{path}: unreadable MCAP ({type(err).__name__}: {err}); "
                f"try `snorkel-hil log check {path}` and `snorkel-hil log recover {path}`"
            ) from err
