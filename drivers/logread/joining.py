"""`merge`: join two complete logs of one run (e.g. station side + CAN side) in log-time order.

Each log is read in the order its messages lie in the file, which is their log-time order when
they were written as they came (the recorder and the CAN tap do): the two streams are then merged
as they are. mcap's log-time-ordered read sorts every message through a heap of Python objects:
a lockstep run's log and its vehicle's CAN part (48 000 messages) merged in 0.65 s that way and in
0.41-0.50 s in file order; two whole run logs (96 000) in 1.9 s and 1.0 s. A stream found out of order
(a log written by another tool) makes the merge start again with that ordered read. Both give
the same file: mcap orders equal log times by their place in the file, as the file order does."""

from __future__ import annotations

import heapq
import os
from collections.abc import Iterator

from mcap.reader import SeekingReader
from mcap.records import Message
from mcap.writer import Writer as McapWriter

from drivers.errors import LogError
from drivers.logread.files import CORRUPT_DATA_ERRORS, create_output, has_footer, open_log
from drivers.logread.read import info
from drivers.logread.records import LogInfo


class _OutOfLogTimeOrder(Exception):
    """A log's file order is not its log-time order: merge it through mcap's ordered read."""


def merge(a: str | os.PathLike[str], b: str | os.PathLike[str], dst: str | os.PathLike[str]) -> LogInfo:
    """Join two complete logs of one run into ``dst`` in log-time order.

    Channels with the same topic and schema become one channel; the same topic
    with different schemas is an error.  Metadata and attachments of both are
    kept (exact duplicates once).  Messages that are exact duplicates (same
    topic, log time and bytes) are written once.
    """
    try:
        return merge_logs(a, b, dst, file_order=True)
    except _OutOfLogTimeOrder:
        return merge_logs(a, b, dst, file_order=False)


def merge_logs(
    a: str | os.PathLike[str], b: str | os.PathLike[str], dst: str | os.PathLike[str], *, file_order: bool
) -> LogInfo:
    """`merge` with each log read in file order (``file_order``: raises _OutOfLogTimeOrder at the
    first message older than the one before it) or through mcap's log-time-ordered read."""
    paths = [a, b]
    files = []
    for p in paths:
        f = open_log(p)
        if not has_footer(f):
            f.close()
            raise LogError(f"{p}: damaged log (no footer); run `snorkel-hil log recover {p}` first")
        files.append(f)
    try:
        readers = [SeekingReader(f) for f in files]
        summaries = [r.get_summary() for r in readers]
        headers = [r.get_header() for r in readers]
        out = create_output(dst, paths)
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
                last = -1
                for n, (_, _, msg) in enumerate(readers[i].iter_messages(log_time_order=not file_order)):
                    if msg.log_time < last:
                        raise _OutOfLogTimeOrder(paths[i])
                    last = msg.log_time
                    yield msg.log_time, i, n, msg

            cur_time: int | None = None
            cur_seen: set[tuple[int, bytes]] = set()
            for t, i, _, msg in heapq.merge(stream(0), stream(1)):
                cid = chan_map[i][msg.channel_id]
                if t != cur_time:
                    cur_time, cur_seen = t, set()
                seen_key = (cid, msg.data)
                if seen_key in cur_seen:
                    continue
                cur_seen.add(seen_key)
                w.add_message(cid, t, msg.data, msg.publish_time, msg.sequence)
            w.finish()
    except CORRUPT_DATA_ERRORS as err:  # a corrupt chunk (CRC, decompression) in either log
        raise LogError(
            f"merge of {a} and {b} failed: unreadable MCAP ({type(err).__name__}: {err}); "
            f"`snorkel-hil log recover` the damaged one first"
        ) from err
    finally:
        for f in files:
            f.close()
    return info(dst)
