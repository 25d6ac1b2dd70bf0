"""Read, check, recover, merge and export MCAP logs written by :mod:`drivers.recorder`.

- :func:`iter_messages` yields decoded protobuf messages (mcap's reader with the
  mcap-protobuf-support decoder factory; schemas come from the file itself).
- :func:`info` summarises a log: channels, message counts, time span, metadata,
  attachments.
- :func:`check` scans a possibly damaged file (killed recorder: no footer, a
  truncated last chunk) record by record and reports what is still readable,
  without raising on damage.
- :func:`recover` rewrites every readable record into a new, valid file.
- :func:`merge` joins two logs of one run (e.g. station side + CAN side) in
  log-time order.
- :func:`export_can` writes the ``CanFrame`` channel with python-can's own
  writers (ASC, BLF, canutils .log) so ``python -m can.player`` can replay it.

All functions raise :class:`drivers.errors.LogError` with a message that names the
file and the problem for input they cannot use.
"""
from __future__ import annotations

import heapq
import os
import struct
from dataclasses import asdict, dataclass, field
from io import BytesIO
from pathlib import Path
from typing import IO, Any, Callable, Iterable, Iterator

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
)
from mcap.stream_reader import MAGIC_SIZE, breakup_chunk
from mcap.writer import Writer as McapWriter
from mcap_protobuf.decoder import DecoderFactory

from drivers.errors import LogError

__all__ = [
    "LogMessage",
    "ChannelInfo",
    "LogInfo",
    "CheckReport",
    "iter_messages",
    "info",
    "check",
    "recover",
    "merge",
    "export_can",
    "CAN_FORMATS",
]

MCAP_MAGIC = b"\x89MCAP0\r\n"
CAN_FORMATS = ("asc", "blf", "log")
_RECORD_HEAD = struct.Struct("<BQ")


@dataclass(frozen=True)
class LogMessage:
    topic: str
    schema_name: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    message: Any  # decoded protobuf message


@dataclass
class ChannelInfo:
    topic: str
    schema_name: str
    message_encoding: str
    message_count: int = 0
    first_log_time_ns: int | None = None
    last_log_time_ns: int | None = None


@dataclass
class LogInfo:
    path: str
    size_bytes: int
    complete: bool  # footer and summary present
    library: str
    profile: str
    channels: list[ChannelInfo]
    message_count: int
    start_ns: int | None
    end_ns: int | None
    metadata: dict[str, dict[str, str]]
    attachments: list[dict[str, Any]]  # name, media_type, size_bytes

    @property
    def duration_s(self) -> float:
        return 0.0 if self.start_ns is None or self.end_ns is None else (self.end_ns - self.start_ns) / 1e9

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["duration_s"] = self.duration_s
        return d


@dataclass
class CheckReport:
    path: str
    size_bytes: int
    complete: bool  # footer and closing magic found
    readable_bytes: int  # end of the last intact record
    channels: list[ChannelInfo]
    message_count: int
    first_log_time_ns: int | None
    last_good_log_time_ns: int | None
    chunks_read: int
    chunks_damaged: int
    undecodable_messages: int
    metadata: list[str]
    attachments: list[str]
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.complete and not self.problems

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["ok"] = self.ok
        return d


# ---- opening -------------------------------------------------------------------------


def _open(path: str | os.PathLike[str]) -> IO[bytes]:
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


def _has_footer(f: IO[bytes]) -> bool:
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


class _Decoders:
    """Protobuf decoders per schema, from the schemas stored in the file."""

    def __init__(self) -> None:
        self._factory = DecoderFactory()
        self._by_channel: dict[int, Callable[[bytes], Any] | None] = {}

    def decode(self, schema: Schema | None, channel: Channel, data: bytes) -> Any:
        try:
            dec = self._by_channel[channel.id]
        except KeyError:
            dec = self._factory.decoder_for(channel.message_encoding, schema)
            self._by_channel[channel.id] = dec
        if dec is None:
            raise LogError(
                f"channel {channel.topic!r}: no protobuf schema (message encoding "
                f"{channel.message_encoding!r}, schema {schema.name if schema else None!r})"
            )
        return dec(data)


# ---- tolerant scanning -------------------------------------------------------------------


class _Scan:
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
        f = _open(self.path)
        with f:
            self.size_bytes = f.seek(0, os.SEEK_END)
            f.seek(MAGIC_SIZE)
            pos = MAGIC_SIZE
            self.readable_bytes = pos
            while True:
                head = f.read(_RECORD_HEAD.size)
                if not head:
                    self.problems.append(
                        f"no footer: file ends after the record ending at byte {pos} (recording was interrupted)"
                    )
                    return
                if len(head) < _RECORD_HEAD.size:
                    self.problems.append(f"truncated at byte {self.size_bytes}: inside a record header at byte {pos}")
                    return
                opcode, length = _RECORD_HEAD.unpack(head)
                available = self.size_bytes - pos - _RECORD_HEAD.size
                if length > available:
                    self.problems.append(
                        f"truncated at byte {self.size_bytes}: the {_opname(opcode)} record at byte {pos} "
                        f"needs {length} bytes, only {available} are there"
                    )
                    return
                body = f.read(length)
                rec_pos = pos
                pos += _RECORD_HEAD.size + length
                try:
                    records = self._parse(opcode, length, body)
                except Exception as err:  # damaged record: report, skip it (its length was sane)
                    if opcode == Opcode.CHUNK:
                        self.chunks_damaged += 1
                    self.problems.append(f"damaged {_opname(opcode)} record at byte {rec_pos}: {err}")
                    self.readable_bytes = pos
                    continue
                self.readable_bytes = pos
                for r in records:
                    if isinstance(r, Footer):
                        self.complete = f.read(MAGIC_SIZE) == MCAP_MAGIC
                        if not self.complete:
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


def _opname(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower().replace("_", " ")
    except ValueError:
        return f"unknown (opcode 0x{opcode:02x})"


# ---- reading -----------------------------------------------------------------------------------


def iter_messages(
    path: str | os.PathLike[str], topics: Iterable[str] | None = None, *, damaged_ok: bool = False
) -> Iterator[LogMessage]:
    """Decoded messages of a log, in log-time order.

    A damaged file (no footer) raises LogError unless ``damaged_ok``, in which
    case its readable messages are yielded in file order.
    """
    topic_set = set(topics) if topics is not None else None
    decoders = _Decoders()
    f = _open(path)
    with f:
        if _has_footer(f):
            reader = SeekingReader(f)
            try:
                for schema, channel, msg in reader.iter_messages(topics=topic_set, log_time_order=True):
                    yield LogMessage(
                        channel.topic,
                        schema.name if schema else "",
                        msg.log_time,
                        msg.publish_time,
                        msg.sequence,
                        decoders.decode(schema, channel, msg.data),
                    )
            except (McapError, struct.error, ValueError) as err:
                raise LogError(f"{path}: unreadable MCAP ({err}); try `snorkel-hil log check {path}`") from err
            return
    if not damaged_ok:
        raise LogError(f"{path}: damaged log (no footer); run `snorkel-hil log recover {path}` first")
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    for r in _Scan(path):
        if isinstance(r, Schema):
            schemas[r.id] = r
        elif isinstance(r, Channel):
            channels[r.id] = r
        elif isinstance(r, Message):
            ch = channels.get(r.channel_id)
            if ch is None or (topic_set is not None and ch.topic not in topic_set):
                continue
            schema = schemas.get(ch.schema_id)
            yield LogMessage(
                ch.topic, schema.name if schema else "", r.log_time, r.publish_time, r.sequence,
                decoders.decode(schema, ch, r.data),
            )


def info(path: str | os.PathLike[str]) -> LogInfo:
    """Channels, message counts, time span, metadata and attachments of a log.

    Uses the summary section of a complete file; a damaged file is scanned
    (``complete`` is then False).
    """
    f = _open(path)
    with f:
        size = f.seek(0, os.SEEK_END)
        f.seek(0)
        if _has_footer(f):
            try:
                reader = SeekingReader(f)
                header = reader.get_header()
                summary = reader.get_summary()
                if summary is not None and summary.statistics is not None:
                    stats = summary.statistics
                    chans = [
                        ChannelInfo(
                            c.topic,
                            summary.schemas[c.schema_id].name if c.schema_id in summary.schemas else "",
                            c.message_encoding,
                            stats.channel_message_counts.get(cid, 0),
                        )
                        for cid, c in sorted(summary.channels.items())
                    ]
                    _fill_channel_spans(summary, chans)
                    n = stats.message_count
                    return LogInfo(
                        str(path), size, True, header.library, header.profile, chans, n,
                        stats.message_start_time if n else None, stats.message_end_time if n else None,
                        {m.name: dict(m.metadata) for m in reader.iter_metadata()},
                        [
                            {"name": a.name, "media_type": a.media_type, "size_bytes": a.data_size}
                            for a in summary.attachment_indexes
                        ],
                    )
            except (McapError, struct.error, ValueError, KeyError) as err:
                raise LogError(f"{path}: damaged summary section ({err}); run `snorkel-hil log check {path}`") from err
    rep = check(path, decode=False)
    return LogInfo(
        str(path), rep.size_bytes, False, "", "", rep.channels, rep.message_count,
        rep.first_log_time_ns, rep.last_good_log_time_ns, _scan_metadata(path), [{"name": a} for a in rep.attachments],
    )


def _fill_channel_spans(summary: Any, chans: list[ChannelInfo]) -> None:
    """Per-channel first/last log time from the chunk indexes (chunk granularity, exact at the ends)."""
    # Chunk indexes only give spans per chunk; per channel we take the chunks holding the channel.
    by_topic = {c.topic: c for c in chans}
    id_to_topic = {cid: c.topic for cid, c in summary.channels.items()}
    for ci in summary.chunk_indexes:
        for cid in ci.message_index_offsets:
            ch = by_topic.get(id_to_topic.get(cid, ""))
            if ch is None:
                continue
            if ch.first_log_time_ns is None or ci.message_start_time < ch.first_log_time_ns:
                ch.first_log_time_ns = ci.message_start_time
            if ch.last_log_time_ns is None or ci.message_end_time > ch.last_log_time_ns:
                ch.last_log_time_ns = ci.message_end_time


def _scan_metadata(path: str | os.PathLike[str]) -> dict[str, dict[str, str]]:
    return {r.name: dict(r.metadata) for r in _Scan(path) if isinstance(r, Metadata)}


def check(path: str | os.PathLike[str], *, decode: bool = True) -> CheckReport:
    """What a (possibly damaged) log still holds. Never raises on damage, only on a non-MCAP input.

    With ``decode`` every readable message is also decoded with its schema and
    failures are counted in ``undecodable_messages``.
    """
    scan = _Scan(path)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    infos: dict[int, ChannelInfo] = {}
    metadata: list[str] = []
    attachments: list[str] = []
    orphans = 0
    undecodable = 0
    first: int | None = None
    last: int | None = None
    n = 0
    decoders = _Decoders()
    for r in scan:
        if isinstance(r, Message):
            ci = infos.get(r.channel_id)
            if ci is None:
                orphans += 1
                continue
            if decode:
                try:
                    decoders.decode(schemas.get(channels[r.channel_id].schema_id), channels[r.channel_id], r.data)
                except Exception:
                    undecodable += 1
            n += 1
            t = r.log_time
            ci.message_count += 1
            if ci.first_log_time_ns is None or t < ci.first_log_time_ns:
                ci.first_log_time_ns = t
            if ci.last_log_time_ns is None or t > ci.last_log_time_ns:
                ci.last_log_time_ns = t
            if first is None or t < first:
                first = t
            if last is None or t > last:
                last = t
        elif isinstance(r, Schema):
            schemas[r.id] = r
        elif isinstance(r, Channel):
            if r.id not in infos:
                s = schemas.get(r.schema_id)
                infos[r.id] = ChannelInfo(r.topic, s.name if s else "", r.message_encoding)
            channels[r.id] = r
        elif isinstance(r, Metadata):
            metadata.append(r.name)
        elif isinstance(r, Attachment):
            attachments.append(r.name)
    problems = list(scan.problems)
    if orphans:
        problems.append(f"{orphans} messages refer to a channel record that was not found")
    if undecodable:
        problems.append(f"{undecodable} messages do not decode with their schema")
    return CheckReport(
        str(path), scan.size_bytes, scan.complete, scan.readable_bytes,
        [infos[k] for k in sorted(infos)], n, first, last,
        scan.chunks_read, scan.chunks_damaged, undecodable, metadata, attachments, problems,
    )


# ---- rewriting ---------------------------------------------------------------------------------


def _create(dst: str | os.PathLike[str], sources: Iterable[str | os.PathLike[str]]) -> IO[bytes]:
    d = Path(dst)
    for s in sources:
        if d.exists() and Path(s).exists() and os.path.samefile(d, s):
            raise LogError(f"{d}: output would overwrite its input; choose another output path")
    try:
        return open(d, "wb")
    except OSError as err:
        raise LogError(f"{d}: cannot create: {err.strerror}") from err


@dataclass
class RecoverResult:
    src: CheckReport
    dst: str
    messages_written: int


def recover(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> RecoverResult:
    """Rewrite every readable record of ``src`` (schemas, channels, messages,
    metadata, attachments) into a new valid MCAP file ``dst``."""
    scan = _Scan(src)
    records = iter(scan)
    try:
        first = next(records)
    except StopIteration:
        raise LogError(f"{src}: nothing readable after the MCAP magic ({'; '.join(scan.problems)})") from None
    header = first if isinstance(first, Header) else Header("", "")
    out = _create(dst, [src])
    schema_map: dict[int, int] = {}
    channel_map: dict[int, int] = {}
    written = 0
    with out:
        w = McapWriter(out)
        w.start(profile=header.profile, library=header.library or "snorkel-hil log recover")

        def handle(r: Any) -> None:
            nonlocal written
            if isinstance(r, Message):
                cid = channel_map.get(r.channel_id)
                if cid is not None:
                    w.add_message(cid, r.log_time, r.data, r.publish_time, r.sequence)
                    written += 1
            elif isinstance(r, Schema):
                if r.id not in schema_map:
                    schema_map[r.id] = w.register_schema(r.name, r.encoding, r.data)
            elif isinstance(r, Channel):
                if r.id not in channel_map and (r.schema_id == 0 or r.schema_id in schema_map):
                    channel_map[r.id] = w.register_channel(
                        r.topic, r.message_encoding, schema_map.get(r.schema_id, 0), dict(r.metadata)
                    )
            elif isinstance(r, Metadata):
                w.add_metadata(r.name, dict(r.metadata))
            elif isinstance(r, Attachment):
                w.add_attachment(r.create_time, r.log_time, r.name, r.media_type, r.data)

        if not isinstance(first, Header):
            handle(first)
        for r in records:
            handle(r)
        w.finish()
    return RecoverResult(check(src, decode=False), str(dst), written)


def merge(
    a: str | os.PathLike[str], b: str | os.PathLike[str], dst: str | os.PathLike[str]
) -> LogInfo:
    """Join two complete logs of one run into ``dst`` in log-time order.

    Channels with the same topic and schema become one channel; the same topic
    with different schemas is an error.  Metadata and attachments of both are
    kept (exact duplicates once).  Messages that are exact duplicates (same
    topic, log time and bytes) are written once.
    """
    paths = [a, b]
    files = []
    for p in paths:
        f = _open(p)
        if not _has_footer(f):
            f.close()
            raise LogError(f"{p}: damaged log (no footer); run `snorkel-hil log recover {p}` first")
        files.append(f)
    try:
        readers = [SeekingReader(f) for f in files]
        summaries = [r.get_summary() for r in readers]
        headers = [r.get_header() for r in readers]
        out = _create(dst, paths)
        with out:
            w = McapWriter(out)
            w.start(profile=headers[0].profile, library=headers[0].library or "snorkel-hil log merge")
            schema_ids: dict[tuple[str, str, bytes], int] = {}
            topic_schema: dict[str, tuple[str, str, bytes]] = {}
            topic_channel: dict[tuple[str, str], int] = {}
            chan_map: list[dict[int, int]] = [{}, {}]
            for i, s in enumerate(summaries):
                if s is None:
                    raise LogError(f"{paths[i]}: no summary section; run `snorkel-hil log recover {paths[i]}` first")
                for cid, ch in sorted(s.channels.items()):
                    sc = s.schemas.get(ch.schema_id)
                    key = (sc.name, sc.encoding, sc.data) if sc else ("", "", b"")
                    prev = topic_schema.get(ch.topic)
                    if prev is not None and prev != key:
                        raise LogError(
                            f"{paths[i]}: topic {ch.topic!r} has schema {key[0]!r} but {paths[0]} records it "
                            f"as {prev[0]!r}; these logs cannot be merged"
                        )
                    topic_schema[ch.topic] = key
                    if sc is None:
                        sid = 0
                    elif key in schema_ids:
                        sid = schema_ids[key]
                    else:
                        sid = schema_ids[key] = w.register_schema(*key)
                    ck = (ch.topic, ch.message_encoding)
                    if ck not in topic_channel:
                        topic_channel[ck] = w.register_channel(ch.topic, ch.message_encoding, sid, dict(ch.metadata))
                    chan_map[i][cid] = topic_channel[ck]
            seen_meta: set[tuple[str, tuple[tuple[str, str], ...]]] = set()
            seen_att: set[tuple[str, bytes]] = set()
            for r in readers:
                for m in r.iter_metadata():
                    k = (m.name, tuple(sorted(m.metadata.items())))
                    if k not in seen_meta:
                        seen_meta.add(k)
                        w.add_metadata(m.name, dict(m.metadata))
                for at in r.iter_attachments():
                    if (at.name, at.data) not in seen_att:
                        seen_att.add((at.name, at.data))
                        w.add_attachment(at.create_time, at.log_time, at.name, at.media_type, at.data)

            def stream(i: int) -> Iterator[tuple[int, int, int, Message]]:
                for n, (_, _, msg) in enumerate(readers[i].iter_messages(log_time_order=True)):
                    yield msg.log_time, i, n, msg

            cur_time: int | None = None
            cur_seen: set[tuple[int, bytes]] = set()
            for t, i, _, msg in heapq.merge(stream(0), stream(1)):
                cid = chan_map[i][msg.channel_id]
                if t != cur_time:
                    cur_time, cur_seen = t, set()
                k = (cid, msg.data)
                if k in cur_seen:
                    continue
                cur_seen.add(k)
                w.add_message(cid, t, msg.data, msg.publish_time, msg.sequence)
            w.finish()
    except (McapError, struct.error) as err:
        raise LogError(f"merge of {a} and {b} failed: unreadable MCAP ({err})") from err
    finally:
        for f in files:
            f.close()
    return info(dst)


# ---- CAN export ---------------------------------------------------------------------------------


def _can_topics(path: str | os.PathLike[str], topic: str | None) -> list[str]:
    chans = info(path).channels
    if topic is not None:
        if not any(c.topic == topic for c in chans):
            raise LogError(f"{path}: no channel {topic!r} (channels: {', '.join(c.topic for c in chans) or 'none'})")
        return [topic]
    found = [c.topic for c in chans if c.schema_name.rsplit(".", 1)[-1] == "CanFrame"]
    if not found:
        raise LogError(
            f"{path}: no CanFrame channel (channels: "
            f"{', '.join(f'{c.topic} [{c.schema_name}]' for c in chans) or 'none'})"
        )
    return found


def can_message(frame: Any, log_time_ns: int) -> Any:
    """python-can Message from a decoded ``snorkel.CanFrame`` (stamp_ns, arbitration_id, data, direction, bus)."""
    import can

    stamp = getattr(frame, "stamp_ns", 0) or log_time_ns
    arb = int(frame.arbitration_id)
    ext = bool(getattr(frame, "is_extended_id", False)) or arb > 0x7FF
    direction = getattr(frame, "direction", "rx")
    is_rx = (direction.lower() != "tx") if isinstance(direction, str) else int(direction) != 1
    bus = getattr(frame, "bus", "") or None
    data = bytes(frame.data)
    return can.Message(
        timestamp=stamp / 1e9,
        arbitration_id=arb,
        is_extended_id=ext,
        data=data,
        dlc=len(data),
        is_rx=is_rx,
        channel=bus,
        is_fd=len(data) > 8,
    )


def export_can(
    path: str | os.PathLike[str], fmt: str, out: str | os.PathLike[str], topic: str | None = None
) -> int:
    """Write the CAN frames of a log to ``out`` as ``asc``, ``blf`` or ``log`` (canutils);
    returns the number of frames.  Frames are taken from every channel whose schema is
    ``CanFrame`` (or from ``topic``), in log-time order."""
    import can

    if fmt not in CAN_FORMATS:
        raise LogError(f"unknown CAN log format {fmt!r}; expected one of {', '.join(CAN_FORMATS)}")
    topics = _can_topics(path, topic)
    writer_cls = {"asc": can.ASCWriter, "blf": can.BLFWriter, "log": can.CanutilsLogWriter}[fmt]
    try:
        writer = writer_cls(str(out))
    except OSError as err:
        raise LogError(f"{out}: cannot create: {err.strerror}") from err
    n = 0
    try:
        for m in iter_messages(path, topics, damaged_ok=True):
            writer.on_message_received(can_message(m.message, m.log_time_ns))
            n += 1
    finally:
        writer.stop()
    return n
