"""`export_can`: the CanFrame channels of a log through python-can's own writers (ASC, BLF,
canutils .log), so ``python -m can.player`` can replay them.
"""

from __future__ import annotations

import os
from typing import Any

from drivers.errors import LogError
from drivers.logread.read import info, iter_messages

CAN_FORMATS = ("asc", "blf", "log")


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


def export_can(path: str | os.PathLike[str], fmt: str, out: str | os.PathLike[str], topic: str | None = None) -> int:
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
