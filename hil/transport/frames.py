"""Frame I/O shared by the world and vehicle processes: strict decode, bad-frame counting."""

from __future__ import annotations

import math

import can

from drivers.bus import BusReceiveError
from drivers.can_codec import BadFrameCounter, CanCodec, FrameError


class FramePort:
    """A bus handle plus the codec: send physical signal dicts, receive decoded frames.

    Bad frames (unknown id, wrong DLC, out of range, NaN, remote/extended/FD frames, and on udp
    datagrams that are not CAN frames at all: "not_can") are counted per kind and dropped; they
    never raise.
    """

    def __init__(self, handle, codec: CanCodec):
        self.handle = handle
        self.codec = codec
        self.bad = BadFrameCounter()
        self.sent = 0
        self.received = 0
        self.events: list[str] = []
        self._ids = {m: codec.frame_id(m) for m in codec.message_names()}
        if hasattr(handle, "on_not_can"):  # udp: a datagram that is not a CAN frame is a bad frame too
            handle.on_not_can = lambda: self.bad.count("not_can")

    def send(self, name: str, signals: dict[str, float]) -> None:
        self.handle.send_frame(self._ids[name], self.codec.encode(name, signals))
        self.sent += 1

    def recv_or_report(self, timeout: float | None) -> tuple[str, dict[str, float], float] | None:
        """`recv`, but a receive error (python-can/OS; the handle has already been reopened) is
        appended to `events` and returns None instead of raising: for loops that must survive it."""
        try:
            return self.recv(timeout)
        except BusReceiveError as err:
            self.events.append(f"receive error: {err}")
            return None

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
