"""`recover`: rewrite every readable record of a damaged log into a new, valid MCAP file."""

from __future__ import annotations

import os
from typing import Any

from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.writer import Writer as McapWriter

from drivers.errors import LogError
from drivers.logread.damage import Scan
from drivers.logread.files import create_output
from drivers.logread.integrity import check
from drivers.logread.records import RecoverResult


def recover(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> RecoverResult:
    """Rewrite every readable record of ``src`` (schemas, channels, messages,
    metadata, attachments) into a new valid MCAP file ``dst``."""
    scan = Scan(src)
    records = iter(scan)
    try:
        first = next(records)
    except StopIteration:
        raise LogError(f"{src}: nothing readable after the MCAP magic ({'; '.join(scan.problems)})") from None
    header = first if isinstance(first, Header) else Header("", "")
    out = create_output(dst, [src])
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
