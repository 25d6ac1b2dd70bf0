"""Frame I/O shared by the world and vehicle processes: strict decode, bad-frame counting."""
from __future__ import annotations

import math

import can

from drivers.can_codec import BadFrameCounter, CanCodec, FrameError


class FramePort:
    """A bus handle plus the codec: send physical signal dicts, receive decoded frames.

    Bad frames (unknown id, wrong DLC, out of range, NaN, remote/extended/FD frames) are counted
    per kind and dropped; they never raise.
    """

    def __init__(self, handle, codec: CanCodec):
        self.handle = handle
        self.codec = codec
        self.bad = BadFrameCounter()
        self.sent = 0
        self.received = 0
        self._ids = {m: codec.frame_id(m) for m in codec.message_names()}

    def send(self, name: str, signals: dict[str, float]) -> None:
        self.handle.send_frame(self._ids[name], self.codec.encode(name, signals))
        self.sent += 1

    def recv(self, timeout: float | None) -> tuple[str, dict[str, float], float] | None:
        """Next good frame as (message, signals, receive timestamp) or None on timeout."""
        msg: can.Message | None = self.handle.recv(timeout)
        if msg is None:
            return None
        self.received += 1
        if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame or getattr(msg, "is_fd", False):
            self.bad.count("bad_format")
            return None
        try:
            name, sig = self.codec.decode(msg.arbitration_id, bytes(msg.data))
        except FrameError as err:
            self.bad.count(err)
            return None
        for v in sig.values():
            if not math.isfinite(v):
                self.bad.count("nan")
                return None
        return name, sig, msg.timestamp
