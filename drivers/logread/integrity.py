"""`check`: what a (possibly damaged) log still holds, as a CheckReport; never raises on damage."""

from __future__ import annotations

import os

from mcap.records import Attachment, Channel, Message, Metadata, Schema

from drivers.logread.damage import Scan
from drivers.logread.files import Decoders
from drivers.logread.records import ChannelInfo, CheckReport


def check(path: str | os.PathLike[str], *, decode: bool = True) -> CheckReport:
    """What a (possibly damaged) log still holds. Never raises on damage, only on a non-MCAP input.

    With ``decode`` every readable message is also decoded with its schema and
    failures are counted in ``undecodable_messages``.
    """
    scan = Scan(path)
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
    decoders = Decoders()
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
        str(path),
        scan.size_bytes,
        scan.complete,
        scan.readable_bytes,
        [infos[k] for k in sorted(infos)],
        n,
        first,
        last,
        scan.chunks_read,
        scan.chunks_damaged,
        undecodable,
        metadata,
        attachments,
        problems,
    )
