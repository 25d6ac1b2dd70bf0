"""`merge`: join two complete logs of one run (e.g. station side + CAN side) in log-time order."""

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


def merge(a: str | os.PathLike[str], b: str | os.PathLike[str], dst: str | os.PathLike[str]) -> LogInfo:
    """Join two complete logs of one run into ``dst`` in log-time order.

    Channels with the same topic and schema become one channel; the same topic
    with different schemas is an error.  Metadata and attachments of both are
    kept (exact duplicates once).  Messages that are exact duplicates (same
    topic, log time and bytes) are written once.
    """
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
                for n, (_, _, msg) in enumerate(readers[i].iter_messages(log_time_order=True)):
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
