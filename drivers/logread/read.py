"""Reading a log: decoded messages in log-time order (`iter_messages`) and its summary (`info`).

A complete file is read through its summary section and indexes (mcap's SeekingReader); a damaged
one through the tolerant scan (drivers/logread/damage.py).
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterable, Iterator
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Metadata, Schema

from drivers.errors import LogError
from drivers.logread.damage import Scan
from drivers.logread.files import CORRUPT_DATA_ERRORS, Decoders, has_footer, open_log
from drivers.logread.integrity import check
from drivers.logread.records import ChannelInfo, LogInfo, LogMessage


def iter_messages(
    path: str | os.PathLike[str],
    topics: Iterable[str] | None = None,
    *,
    damaged_ok: bool = False,
    log_time_order: bool = True,
) -> Iterator[LogMessage]:
    """Decoded messages of a log, in log-time order (``log_time_order=False``: in file order, about
    half the time for a large log; the caller sorts, e.g. by ``sequence``).

    A damaged file (no footer) raises LogError unless ``damaged_ok``, in which
    case its readable messages are yielded in file order.
    """
    topic_set = set(topics) if topics is not None else None
    decoders = Decoders()
    f = open_log(path)
    with f:
        if has_footer(f):
            reader = SeekingReader(f)
            try:
                for schema, channel, msg in reader.iter_messages(topics=topic_set, log_time_order=log_time_order):
                    yield LogMessage(
                        channel.topic,
                        schema.name if schema else "",
                        msg.log_time,
                        msg.publish_time,
                        msg.sequence,
                        decoders.decode(schema, channel, msg.data),
                    )
            except CORRUPT_DATA_ERRORS as err:  # a corrupt chunk (CRC, decompression) or message
                raise LogError(
                    f"{path}: unreadable MCAP ({type(err).__name__}: {err}); "
                    f"try `snorkel-hil log check {path}` and `snorkel-hil log recover {path}`"
                ) from err
            return
    if not damaged_ok:
        raise LogError(f"{path}: damaged log (no footer); run `snorkel-hil log recover {path}` first")
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    for r in Scan(path):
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
                ch.topic,
                schema.name if schema else "",
                r.log_time,
                r.publish_time,
                r.sequence,
                decoders.decode(schema, ch, r.data),
            )


def info(path: str | os.PathLike[str]) -> LogInfo:
    """Channels, message counts, time span, metadata and attachments of a log.

    Uses the summary section of a complete file; a damaged file is scanned
    (``complete`` is then False).
    """
    f = open_log(path)
    with f:
        size = f.seek(0, os.SEEK_END)
        f.seek(0)
        if has_footer(f):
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
                        str(path),
                        size,
                        True,
                        header.library,
                        header.profile,
                        chans,
                        n,
                        stats.message_start_time if n else None,
                        stats.message_end_time if n else None,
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
        str(path),
        rep.size_bytes,
        False,
        "",
        "",
        rep.channels,
        rep.message_count,
        rep.first_log_time_ns,
        rep.last_good_log_time_ns,
        _scan_metadata(path),
        [{"name": a} for a in rep.attachments],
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
    return {r.name: dict(r.metadata) for r in Scan(path) if isinstance(r, Metadata)}


def attachment(path: str | os.PathLike[str], name: str) -> bytes | None:
    """The data of the attachment called ``name`` (e.g. ``configs/vehicle.toml``), None when the log
    has none by that name.  A damaged file (no footer) is scanned for it."""
    from mcap.records import Attachment

    f = open_log(path)
    with f:
        if has_footer(f):
            try:
                for a in SeekingReader(f).iter_attachments():
                    if a.name == name:
                        return bytes(a.data)
                return None
            except (McapError, struct.error, ValueError) as err:
                raise LogError(f"{path}: unreadable MCAP ({err}); try `snorkel-hil log check {path}`") from err
    for r in Scan(path):
        if isinstance(r, Attachment) and r.name == name:
            return bytes(r.data)
    return None


def attachments(path: str | os.PathLike[str]) -> dict[str, bytes]:
    """Name -> content of every attachment of a complete log (the config files a run attached)."""
    f = open_log(path)
    with f:
        if not has_footer(f):
            raise LogError(f"{path}: damaged log (no footer); run `snorkel-hil log recover {path}` first")
        try:
            return {a.name: bytes(a.data) for a in SeekingReader(f).iter_attachments()}
        except (McapError, struct.error, ValueError) as err:
            raise LogError(f"{path}: unreadable MCAP ({err}); try `snorkel-hil log check {path}`") from err
