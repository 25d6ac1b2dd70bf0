"""The soak's two ends on the CAN bus (hil/soak.py): a raw python-can writer of malformed frames,
and a reader that keeps every thruster setpoint the vehicle sends and every thruster status the
world's boards send, by control step (what "no thrust while disarmed or in failsafe" is judged on).

Both open the run's bus like any other node (drivers.bus.open_bus, in the bus's private network
namespace: the soak runs inside it).  The writer's frames are ones every receiver must drop and
count (hil/transport/frames.py FramePort): an id the DBC does not define, a DBC id with the wrong
length, a 29-bit id, a remote request, an error frame, and on udp a datagram that is not a
python-can frame at all.  A process drops the ids it sends itself before decoding, so what each
must count is what was sent with an id it does not send (:func:`expected_counts`).
"""

from __future__ import annotations

import random
import socket
import threading
from typing import Any

import can

from drivers.bus import BusHandle, open_bus, udp_group
from drivers.can_codec import CanCodec

#: Malformed kinds, each under the FramePort counter that must count it.
BAD_KINDS = {
    "unknown_id": "unknown_id",
    "bad_dlc": "bad_dlc",
    "extended": "bad_format",
    "remote": "bad_format",
    "error": "bad_format",
    "not_can": "not_can",
}
#: Thruster boards in setpoint order (the vehicle's THR_SETPOINT_*, the world's THR_STATUS_*).
THRUSTERS = ("PORT", "STBD", "VFWD", "VAFT")
#: Setpoints arrive stamped with the control step modulo this (the DBC's 16-bit ``step`` signal).
STEP_MODULO = 1 << 16


def own_ids(codec: CanCodec) -> dict[str, frozenset[int]]:
    """The ids each bus process sends itself (and so drops before decoding)."""
    world = frozenset().union(*(codec.frame_ids_sent_by(n) for n in codec.node_names() if n != "vehicle"))
    return {"world": world, "vehicle": codec.frame_ids_sent_by("vehicle")}


def malformed(codec: CanCodec, n: int, seed: int, udp: bool) -> list[tuple[str, Any]]:
    """``n`` (kind, can.Message | bytes) every receiver must reject; bytes are raw udp datagrams."""
    rng = random.Random(seed)
    names = codec.message_names()
    known = {codec.frame_id(m) for m in names}
    unknown = [i for i in range(0x800) if i not in known]
    kinds = [k for k in BAD_KINDS if udp or k != "not_can"]
    out: list[tuple[str, Any]] = []
    for j in range(n):
        kind = kinds[j % len(kinds)]
        if kind == "unknown_id":
            out.append(
                (
                    kind,
                    can.Message(
                        arbitration_id=rng.choice(unknown), data=rng.randbytes(rng.randint(0, 8)), is_extended_id=False
                    ),
                )
            )
        elif kind == "bad_dlc":
            m = rng.choice(names)
            length = rng.choice([x for x in range(9) if x != codec.length(m)])
            out.append(
                (kind, can.Message(arbitration_id=codec.frame_id(m), data=rng.randbytes(length), is_extended_id=False))
            )
        elif kind == "extended":
            fid = rng.randint(0x800, (1 << 29) - 1)
            out.append(
                (kind, can.Message(arbitration_id=fid, data=rng.randbytes(rng.randint(0, 8)), is_extended_id=True))
            )
        elif kind == "remote":
            fid = rng.choice(sorted(known))
            out.append(
                (
                    kind,
                    can.Message(arbitration_id=fid, is_remote_frame=True, dlc=rng.randint(0, 8), is_extended_id=False),
                )
            )
        elif kind == "error":
            out.append(
                (kind, can.Message(arbitration_id=rng.randint(0, 0x7FF), is_error_frame=True, is_extended_id=False))
            )
        else:
            out.append((kind, rng.randbytes(rng.randint(1, 64))))
    return out


def expected_counts(sent: list[tuple[str, Any]], own: frozenset[int]) -> dict[str, int]:
    """What a process that sends ``own`` must count, per FramePort counter."""
    exp: dict[str, int] = {}
    for kind, msg in sent:
        if isinstance(msg, can.Message) and msg.arbitration_id in own:
            continue
        exp[BAD_KINDS[kind]] = exp.get(BAD_KINDS[kind], 0) + 1
    return exp


class BadFrameWriter:
    """Sends malformed bursts on the run's bus; ``sent`` keeps every frame sent (by kind)."""

    def __init__(self, kind: str, port: int | None, codec: CanCodec) -> None:
        self.codec = codec
        self.udp = kind == "udp"
        self.port = port
        self.bus = open_bus(kind, port=port)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM) if self.udp else None
        self.sent: list[tuple[str, Any]] = []

    def burst(self, n: int, seed: int) -> None:
        for kind, msg in malformed(self.codec, n, seed, self.udp):
            if isinstance(msg, bytes):
                assert self._sock is not None
                self._sock.sendto(msg, (udp_group(), self.port))
            else:
                self.bus.send(msg)
            self.sent.append((kind, msg))

    def by_kind(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for kind, _ in self.sent:
            out[kind] = out.get(kind, 0) + 1
        return out

    def close(self) -> None:
        self.bus.shutdown()
        if self._sock is not None:
            self._sock.close()


class ThrustWatch:
    """Reads the bus on its own thread: per control step (mod 2^16), the vehicle's four thrust
    setpoints [N] and the world's four held propeller speed setpoints [rad/s] with each board's
    fault bits (a ``prop_stuck`` board holds its speed whatever it is told: FAULT_STUCK)."""

    def __init__(self, kind: str, port: int | None, codec: CanCodec) -> None:
        self.codec = codec
        self.handle = BusHandle(kind, None, port)
        self._ids = {codec.frame_id(f"THR_SETPOINT_{t}"): ("setpoint", i) for i, t in enumerate(THRUSTERS)}
        self._ids.update({codec.frame_id(f"THR_STATUS_{t}"): ("status", i) for i, t in enumerate(THRUSTERS)})
        self.setpoints_N: dict[int, list[float | None]] = {}
        self.speed_setpoints_rad_s: dict[int, list[float | None]] = {}
        self.fault_bits: dict[int, list[int]] = {}  # per step, each board's THR_STATUS fault_bits
        self.frames = 0
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="soak-thrust-watch", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                msg = self.handle.recv(0.2)
                if msg is None or msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
                    continue
                what = self._ids.get(msg.arbitration_id)
                if what is None:
                    continue
                try:
                    _name, sig = self.codec.decode(msg.arbitration_id, bytes(msg.data))
                except Exception:  # noqa: BLE001 - the writer's bad-length copies of these ids
                    continue
                self.frames += 1
                kind, i = what
                step = int(sig["step"])
                if kind == "setpoint":
                    self.setpoints_N.setdefault(step, [None] * 4)[i] = sig["thrust_setpoint_N"]
                else:
                    self.speed_setpoints_rad_s.setdefault(step, [None] * 4)[i] = sig["prop_speed_setpoint_rad_s"]
                    self.fault_bits.setdefault(step, [0] * 4)[i] = int(sig["fault_bits"])
        except BaseException as err:  # noqa: BLE001 - reported by the soak's verdict
            self.error = err

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.handle.shutdown()
