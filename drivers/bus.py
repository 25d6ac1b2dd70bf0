"""Bus factory: SocketCAN vcan0 where the kernel has it, python-can udp_multicast otherwise.

Transports (``kind``):

- ``vcan``: SocketCAN ``vcan0`` (``scripts/vcan-up`` creates it);
- ``socketcan``: a real SocketCAN interface (default ``can0``);
- ``udp``: python-can ``udp_multicast`` on the group from the DBC
  (``BA_ "SnorkelUdpGroup"``) and a UDP port unique to the run (two udp buses
  on one port see each other whatever their groups; :func:`free_udp_port`);
- ``auto``: ``vcan`` when ``vcan0`` exists in this network namespace and
  ``socket.AF_CAN`` exists, else ``udp``.

A udp bus is only opened inside a private network namespace
(:func:`drivers.netns.in_private_netns`) unless the caller passes
``allow_lan=True``: the multicast route of this host goes out through eth0.

Own frames: udp_multicast delivers every frame to every socket in the group,
including the one that sent it (python-can cannot turn this off).  A
:class:`BusHandle` built with ``own_ids`` (e.g. ``codec.frame_ids_sent_by(node)``)
drops received frames whose id is one it sends itself; :class:`OwnIdFilter`
is the same rule as a callable for code that reads a raw bus.
"""

from __future__ import annotations

import collections
import functools
import os
import re
import select
import socket
import struct
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import can

from drivers import netns
from drivers.errors import BusError, SnorkelError

__all__ = [
    "BUS_KINDS",
    "DEFAULT_UDP_GROUP",
    "BusReceiveError",
    "BusHandle",
    "NotCanDatagram",
    "OwnIdFilter",
    "bus_transport_name",
    "default_bus_kind",
    "free_udp_port",
    "open_bus",
    "resolve_kind",
    "udp_group",
    "vcan_available",
]

BUS_KINDS = ("auto", "vcan", "udp", "socketcan")
DEFAULT_UDP_GROUP = "239.74.163.2"  # python-can's IPv4 default; the DBC's value wins
ENV_BUS = "SNORKEL_BUS"
ENV_PORT = "SNORKEL_UDP_PORT"


class BusReceiveError(SnorkelError):
    """Receiving failed (python-can error or OSError); the handle has been reopened."""


class NotCanDatagram(can.CanOperationError):
    """A udp datagram on the bus's group/port that is not a python-can frame (not msgpack, or not a
    valid ``can.Message``). A bad frame of kind ``not_can``, not a failure of the bus."""


# python-can's udp_multicast wire format (can/interfaces/udp_multicast/utils.py pack_message): a msgpack
# map of 11 entries whose first key is "timestamp" (a float64) and second "arbitration_id".
_PACKED_HEAD = b"\x8b\xa9timestamp\xcb"  # 12 bytes, then the 8-byte float
_PACKED_AID = b"\xaearbitration_id"  # at offset 20; the id's msgpack int at 35


def peek_arbitration_id(data: bytes) -> int | None:
    """The arbitration id of a packed python-can frame without unpacking it, or None when the
    datagram does not start the way python-can's ``pack_message`` writes it (then unpack it)."""
    if len(data) < 40 or not data.startswith(_PACKED_HEAD) or not data.startswith(_PACKED_AID, 20):
        return None
    b = data[35]
    if b < 0x80:
        return b
    if b == 0xCC:
        return data[36]
    if b == 0xCD:
        return (data[36] << 8) | data[37]
    if b == 0xCE:
        return int.from_bytes(data[36:40], "big")
    return None


_SO_TIMESTAMPNS = 35  # as python-can's udp_multicast sets it (SOL_SOCKET)
_TIMESPEC = struct.Struct("@ll")


@functools.cache
def _udp_bus_class():
    from can.interfaces.udp_multicast import UdpMulticastBus
    from can.interfaces.udp_multicast.utils import unpack_message

    class SnorkelUdpBus(UdpMulticastBus):
        """python-can's ``udp_multicast`` bus (same wire format, so ``python -m can.viewer -i udp_multicast``
        and cantools see every frame) that drops the ids in ``drop_ids`` (this process's own frames,
        which udp_multicast always delivers back) *before* msgpack unpack and ``can.Message``
        construction, and raises :class:`NotCanDatagram` for a datagram that is not a frame at all."""

        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self.drop_ids: set[int] | frozenset[int] = frozenset()
            self.dropped = 0
            self._templates: dict[tuple[int, int], tuple[bytes, bytes]] = {}

        def send_data_frame(self, frame_id: int, data: bytes, timeout: float | None = None) -> None:
            """Send a standard data frame: the same bytes as ``send(can.Message(arbitration_id=frame_id,
            data=data, is_extended_id=False))`` (pack_message), without building the Message and the
            msgpack map each time (a per-(id, length) template around the data bytes)."""
            key = (frame_id, len(data))
            t = self._templates.get(key)
            if t is None:
                from can.interfaces.udp_multicast.utils import pack_message

                mark = bytes([0xA5]) * len(data)
                packed = pack_message(can.Message(arbitration_id=frame_id, data=mark, is_extended_id=False))
                i = packed.index(b"\xa4data\xc4" + bytes([len(data)]) + mark) + 7
                t = self._templates[key] = (packed[:i], packed[i + len(data) :])
            self._multicast.send(t[0] + data + t[1], timeout)

        def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
            # Read whatever is queued without a select() per datagram (MSG_DONTWAIT), skip own ids
            # before parsing timestamp or msgpack, and wait in select() only when the queue is empty.
            mc = self._multicast
            sock, anc, nsec = mc._socket, mc.received_ancillary_buffer_size, mc.timestamp_nanosecond
            drop = self.drop_ids
            deadline = None if timeout is None else time.monotonic() + timeout
            while True:
                try:
                    data, ancdata, _flags, _addr = sock.recvmsg(mc.max_buffer, anc, socket.MSG_DONTWAIT)
                except (BlockingIOError, InterruptedError):
                    left = None if deadline is None else deadline - time.monotonic()
                    if left is not None and left <= 0:
                        return None, False
                    try:
                        if not select.select([sock], [], [], left)[0]:
                            return None, False
                    except OSError as exc:
                        raise can.CanOperationError(f"Failed to wait for IP/UDP socket: {exc}") from exc
                    continue
                except OSError as exc:
                    raise can.CanOperationError(f"failed to receive from IP/UDP socket: {exc}") from exc
                if drop and peek_arbitration_id(data) in drop:
                    self.dropped += 1
                    continue
                timestamp = None
                if nsec and len(ancdata) == 1 and ancdata[0][1] == _SO_TIMESTAMPNS:
                    sec, ns = _TIMESPEC.unpack_from(ancdata[0][2])
                    timestamp = sec + ns * 1e-9
                if timestamp is None:
                    timestamp = time.time()
                try:
                    msg = unpack_message(data, replace={"timestamp": timestamp}, check=True)
                except Exception as err:  # noqa: BLE001 - anything msgpack or can.Message rejects
                    raise NotCanDatagram(f"not a python-can frame ({len(data)} bytes): {err}") from err
                if self._can_protocol is not can.CanProtocol.CAN_FD and msg.is_fd:
                    continue
                return msg, False

        def kernel_drops(self) -> int:
            """Datagrams the kernel dropped on this bus's socket (its receive queue was full): its
            row of :func:`udp_socket_table`; 0 once it is closed."""
            try:
                inode = str(os.fstat(self._multicast._socket.fileno()).st_ino)
            except (OSError, ValueError):
                return 0
            return next((row["drops"] for row in udp_socket_table() if row["inode"] == inode), 0)

    return SnorkelUdpBus


def udp_socket_table() -> list[dict[str, Any]]:
    """This network namespace's UDP sockets from /proc/self/net/udp: ``local`` (hex addr:port),
    ``rx_queue`` (bytes), ``inode`` (str), ``drops`` (datagrams the kernel dropped on it)."""
    try:
        with open("/proc/self/net/udp") as f:
            lines = f.read().splitlines()[1:]
    except OSError:
        return []
    rows = []
    for line in lines:
        c = line.split()
        if len(c) >= 13:
            rows.append({"local": c[1], "rx_queue": int(c[4].split(":")[1], 16), "inode": c[9], "drops": int(c[12])})
    return rows


def default_bus_kind() -> str:
    """``$SNORKEL_BUS`` (CI sets ``vcan``) or ``auto``."""
    kind = os.environ.get(ENV_BUS, "auto") or "auto"
    if kind not in BUS_KINDS:
        raise BusError(f"{ENV_BUS}: expected one of {list(BUS_KINDS)}, got {kind!r}")
    return kind


def vcan_available(channel: str = "vcan0") -> bool:
    """SocketCAN ``channel`` is usable here: ``socket.AF_CAN`` exists and the interface is
    in this process's network namespace (/proc/self/net/dev; /sys/class/net/<if> as well
    when sysfs belongs to this namespace)."""
    if not hasattr(socket, "AF_CAN"):
        return False
    try:
        return channel in netns.interfaces()
    except OSError:
        return Path("/sys/class/net", channel).exists()


def resolve_kind(kind: str, channel: str | None = None) -> str:
    """``auto`` -> ``vcan`` or ``udp``; other kinds unchanged (validated)."""
    if kind not in BUS_KINDS:
        raise BusError(f"bus kind: expected one of {list(BUS_KINDS)}, got {kind!r}")
    if kind == "auto":
        return "vcan" if vcan_available(channel or "vcan0") else "udp"
    return kind


def free_udp_port() -> int:
    """A UDP port nobody on this host has bound right now (the kernel's ephemeral choice)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("", 0))
        return int(s.getsockname()[1])


_GROUP_RE = re.compile(r'^BA_\s+"SnorkelUdpGroup"\s+"([^"]+)"\s*;', re.M)


def udp_group(dbc_path: str | Path | None = None) -> str:
    """The udp_multicast group of the DBC (database attribute SnorkelUdpGroup), read without cantools."""
    from drivers.can_codec import default_dbc_path

    try:
        m = _GROUP_RE.search(Path(dbc_path or default_dbc_path()).read_text())
    except OSError:
        m = None
    return m.group(1) if m else DEFAULT_UDP_GROUP


def _refuse_lan() -> BusError:
    vcan = "no vcan0 here" if not vcan_available() else "vcan0 exists: use --bus vcan"
    return BusError(
        "refusing to open a udp_multicast CAN bus outside a private network namespace: its multicast "
        f"route would leave this machine ({vcan}). Either create SocketCAN vcan0 (`sudo scripts/vcan-up`, "
        "needs the vcan kernel module) and use --bus vcan, or run the command with --bus udp as root so it "
        "re-executes itself in a private namespace (unshare --net, lo only, 224.0.0.0/4 -> lo), or under "
        "`--netns NAME`; pass allow_lan=True only if you really want frames on the LAN"
    )


def open_bus(
    kind: str = "auto",
    channel: str | None = None,
    port: int | None = None,
    receive_own_messages: bool = False,
    *,
    allow_lan: bool = False,
    dbc_path: str | Path | None = None,
    **kwargs: Any,
) -> can.BusABC:
    """Open a CAN bus of ``kind`` (see the module docstring).

    Args:
        kind: ``auto`` | ``vcan`` | ``udp`` | ``socketcan``.
        channel: interface (``vcan0``, ``can0``) or, for udp, the multicast group
            (default the DBC's SnorkelUdpGroup).
        port: udp port, unique to the run (default ``$SNORKEL_UDP_PORT``).
        receive_own_messages: SocketCAN only; udp always delivers own frames (filter
            them with :class:`BusHandle` / :class:`OwnIdFilter`).
        allow_lan: open a udp bus even outside a private network namespace.

    Raises:
        BusError: unknown kind, udp outside a private namespace, no port, or the
            bus could not be opened (the python-can error is chained).
    """
    kind = resolve_kind(kind, channel if kind in ("auto", "vcan") else None)
    try:
        if kind in ("vcan", "socketcan"):
            ch = channel or ("vcan0" if kind == "vcan" else "can0")
            if not hasattr(socket, "AF_CAN"):
                raise BusError(f"cannot open SocketCAN {ch}: this Python/kernel has no socket.AF_CAN; use --bus udp")
            return can.Bus(interface="socketcan", channel=ch, receive_own_messages=receive_own_messages, **kwargs)
        if not allow_lan and not netns.in_private_netns():
            raise _refuse_lan()
        if port is None:
            env = os.environ.get(ENV_PORT)
            if not env:
                raise BusError(f"udp bus: expected a port (unique to the run: --port N or ${ENV_PORT}), got none")
            try:
                port = int(env)
            except ValueError:
                raise BusError(f"{ENV_PORT}: expected an integer port 1..65535, got {env!r}") from None
        if not 0 < int(port) < 65536:
            raise BusError(f"udp bus: expected a port in 1..65535, got {port}")
        group = channel or udp_group(dbc_path)
        return _udp_bus_class()(channel=group, port=int(port), **kwargs)
    except SnorkelError:
        raise
    except (can.CanError, OSError, ValueError, ImportError) as err:
        raise BusError(f"cannot open {kind} CAN bus (channel={channel}, port={port}): {err}") from err


def bus_transport_name(bus: Any) -> str:
    """``vcan`` / ``udp`` / ``socketcan`` for a bus (or :class:`BusHandle`); else the python-can interface name."""
    if isinstance(bus, BusHandle):
        bus = bus.bus
    cls = type(bus).__name__
    if cls in ("UdpMulticastBus", "SnorkelUdpBus"):
        return "udp"
    if cls == "SocketcanBus":
        ch = getattr(bus, "channel", None) or getattr(bus, "channel_info", "")
        return "vcan" if "vcan" in str(ch) else "socketcan"
    return cls.removesuffix("Bus").lower() or "unknown"


class OwnIdFilter:
    """``keep(msg)`` is False for frames whose id this process sends itself."""

    def __init__(self, own_ids: Iterable[int] = ()) -> None:
        self.own_ids: set[int] = set(own_ids)
        self.dropped = 0

    def add(self, ids: Iterable[int]) -> None:
        self.own_ids.update(ids)

    def keep(self, msg: can.Message) -> bool:
        if msg.arbitration_id in self.own_ids:
            self.dropped += 1
            return False
        return True

    __call__ = keep


class BusHandle:
    """A bus plus the rules this bench needs around it: own-id filter, reopen, counters.

    ``recv`` drops frames whose id is in ``own_ids`` (every transport: on udp the
    sender hears itself, on vcan other handles of the same process do), and on a
    python-can or OS receive error counts it, reopens the bus and raises
    :class:`BusReceiveError` so the caller's supervisor sees it (nothing is
    swallowed).  ``reopen()`` can also be called directly, e.g. when the bus went
    silent.
    """

    def __init__(
        self,
        kind: str = "auto",
        channel: str | None = None,
        port: int | None = None,
        *,
        own_ids: Iterable[int] = (),
        allow_lan: bool = False,
        receive_own_messages: bool = False,
        dbc_path: str | Path | None = None,
    ) -> None:
        self.kind = resolve_kind(kind, channel if kind in ("auto", "vcan") else None)
        self.channel, self.port = channel, port
        self._receive_own_messages, self._allow_lan, self._dbc_path = receive_own_messages, allow_lan, dbc_path
        self.filter = OwnIdFilter(own_ids)
        self.receive_errors = 0
        self.reopens = 0
        self.sent = 0
        self.received = 0
        self.not_can = 0
        self.on_not_can = None  # called once per NotCanDatagram (FramePort counts it as a bad frame)
        self._dropped_before = 0  # own frames the udp bus dropped before unpacking (bus handles since closed)
        self.closed_kernel_drops = 0  # datagrams the kernel dropped on bus sockets a reopen closed
        self._pending: collections.deque[can.Message] = collections.deque()  # queued when a reopen closed a bus
        self.bus: can.BusABC = self._open()

    def _open(self) -> can.BusABC:
        bus = open_bus(
            self.kind,
            self.channel,
            self.port,
            receive_own_messages=self._receive_own_messages,
            allow_lan=self._allow_lan,
            dbc_path=self._dbc_path,
        )
        if hasattr(bus, "drop_ids"):  # SnorkelUdpBus: own ids dropped before msgpack unpack
            bus.drop_ids = self.filter.own_ids
        return bus

    @property
    def transport(self) -> str:
        return bus_transport_name(self.bus)

    @property
    def own_dropped(self) -> int:
        return self.filter.dropped + self._dropped_before + getattr(self.bus, "dropped", 0)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.bus.send(msg, timeout)
        self.sent += 1

    def send_frame(self, frame_id: int, data: bytes, timeout: float | None = None) -> None:
        """Send a standard (11-bit) data frame."""
        fast = getattr(self.bus, "send_data_frame", None)
        if fast is not None:  # udp: same datagram, no can.Message / msgpack map per frame
            fast(frame_id, data, timeout)
            self.sent += 1
            return
        self.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False, is_fd=False), timeout)

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """Next frame not sent by this process's own ids, or None after ``timeout`` seconds."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                msg = self._pending.popleft() if self._pending else self.bus.recv(left)
            except NotCanDatagram:
                # one bad datagram, not a bus failure: count it, keep the socket (and what is queued in it)
                self.not_can += 1
                if self.on_not_can is not None:
                    self.on_not_can()
                if deadline is not None and time.monotonic() >= deadline:
                    return None
                continue
            except (can.CanError, OSError) as err:
                self.receive_errors += 1
                self.reopen()
                raise BusReceiveError(
                    f"receive error on {self.kind} bus (error {self.receive_errors}): {err}; bus reopened"
                ) from err
            if msg is None:
                return None
            if self.filter.keep(msg):
                self.received += 1
                return msg
            if deadline is not None and time.monotonic() >= deadline:
                return None

    def reopen(self) -> None:
        """Shut the bus down and open it again with the same parameters.

        Nothing the old bus had queued is lost: its frames are read first (``recv`` returns them
        before the new bus's), its bad datagrams counted, and the kernel's drops on its socket
        kept in ``closed_kernel_drops``.  A frame sent in the few milliseconds between the old
        socket's close and the new one's join is lost, as it would be to a node off the bus."""
        self._take_queued()
        self.closed_kernel_drops += getattr(self.bus, "kernel_drops", lambda: 0)()
        try:
            self.bus.shutdown()
        except Exception:  # noqa: BLE001 - the old handle is being discarded anyway
            pass
        self._dropped_before += getattr(self.bus, "dropped", 0)
        self.bus = self._open()
        self.reopens += 1

    def _take_queued(self, limit: int = 100_000) -> None:
        """Move what the bus has queued now into ``_pending`` (a bus that fails stops it)."""
        for _ in range(limit):
            try:
                msg = self.bus.recv(0)
            except NotCanDatagram:
                self.not_can += 1
                if self.on_not_can is not None:
                    self.on_not_can()
                continue
            except (can.CanError, OSError):
                return
            if msg is None:
                return
            self._pending.append(msg)

    def shutdown(self) -> None:
        self.bus.shutdown()

    def __enter__(self) -> BusHandle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.shutdown()

    def stats(self) -> dict[str, int]:
        return {
            "sent": self.sent,
            "received": self.received,
            "own_dropped": self.own_dropped,
            "receive_errors": self.receive_errors,
            "reopens": self.reopens,
            "not_can": self.not_can,
            "closed_kernel_drops": self.closed_kernel_drops,
        }
