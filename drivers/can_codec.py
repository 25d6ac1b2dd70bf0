"""Fast, strict CAN codec built once from the Snorkel DBC (configs/can/snorkel.dbc).

The DBC is the only place where frame ids, node ids, cycle times and scale
factors live.  It is parsed with cantools once (its description is then cached
by the DBC's hash, drivers/dbc_description.py); for every message a pair of
encode/decode functions is then generated around one precompiled
``struct.Struct`` (all signals are little-endian and byte aligned, which the
loader checks), so a frame costs a few microseconds instead of cantools'
~30 us.  The arithmetic is the same as cantools' conversions (``round`` of
``(value - offset) / scale`` on encode, ``raw * scale + offset`` on decode,
the same range tolerance of ``|scale| * 1e-6``) so both give identical bytes
and values; ``tests/test_can_codec.py`` checks this with hypothesis.

Decoding is strict where cantools' ``db.decode_message`` is lenient: an unknown
id, a DLC that differs from the DBC length (longer or shorter) or a raw value
outside the signal's [minimum, maximum] raises :class:`FrameError` with
``.kind`` in ``{"unknown_id", "bad_dlc", "out_of_range"}``.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from drivers import dbc_description
from drivers.errors import ConfigError
from drivers.errors import FrameError as _BaseFrameError

__all__ = [
    "CanCodec",
    "MessageFunctions",
    "FrameError",
    "BadFrameCounter",
    "FRAME_ERROR_KINDS",
    "frame_bits",
    "bus_load_percent",
    "default_dbc_path",
]

FRAME_ERROR_KINDS = ("unknown_id", "bad_dlc", "out_of_range")


class FrameError(_BaseFrameError):
    """A frame that cannot be encoded or decoded strictly; ``.kind`` says why.

    ``kind`` is one of :data:`FRAME_ERROR_KINDS` for decode errors and
    ``"out_of_range"`` / ``"missing_signal"`` / ``"unknown_message"`` for encode errors.
    """

    def __init__(self, message: str, kind: str, frame_id: int | None = None) -> None:
        super().__init__(message)
        self.kind = kind
        self.frame_id = frame_id


def default_dbc_path() -> Path:
    """The packaged DBC: ``configs/can/snorkel.dbc`` next to the ``configs`` package."""
    import configs

    return Path(configs.__file__).resolve().parent / "can" / "snorkel.dbc"


# --------------------------------------------------------------------------- load


@dataclass(frozen=True)
class _SignalSpec:
    name: str
    start: int  # byte offset
    fmt: str  # struct code
    scale: float
    offset: float
    minimum: float  # physical, as in the DBC (after tolerance: see lo/hi)
    maximum: float
    raw_lo: int  # smallest raw value encode can produce (= decode's accepted minimum)
    raw_hi: int
    kind: str  # "identity" | "int" | "linear" (cantools' conversion classes)
    choices: Mapping[str, int]


_FMT = {(8, False): "B", (8, True): "b", (16, False): "H", (16, True): "h", (32, False): "I", (32, True): "i"}


@dataclass(frozen=True)
class _MessageSpec:
    name: str
    frame_id: int
    length: int
    senders: tuple[str, ...]
    cycle_time_s: float | None
    signals: tuple[_SignalSpec, ...]
    struct: struct.Struct
    encode: Callable[[Mapping[str, Any]], bytes]
    decode: Callable[[bytes], dict[str, float]]
    transcode: Callable[[Mapping[str, Any]], dict[str, float]]  # decode(encode(s)), no bytes made


def _is_integer(x: float) -> bool:
    return float(x).is_integer()


def _signal_spec(path: Path, message: str, sd: Mapping[str, Any]) -> _SignalSpec:
    """One signal of the DBC's description (drivers/dbc_description.py), checked for the fast path."""
    where = f"{path}: message {message} signal {sd['name']}"
    start, length, signed = sd["start"], sd["length"], sd["is_signed"]
    if sd["byte_order"] != "little_endian" or start % 8 or (length, signed) not in _FMT:
        raise ConfigError(
            f"{where}: expected a little-endian, byte-aligned 8/16/32-bit integer signal, "
            f"got start={start} length={length} byte_order={sd['byte_order']}"
        )
    if sd["is_float"] or sd["is_multiplexer"] or sd["multiplexer_ids"]:
        raise ConfigError(f"{where}: float and multiplexed signals are not supported")
    minimum, maximum = sd["minimum"], sd["maximum"]
    if minimum is None or maximum is None:
        raise ConfigError(f"{where}: expected [minimum|maximum] to be set, got [{minimum}|{maximum}]")
    scale, offset = sd["scale"], sd["offset"]
    if scale <= 0:
        raise ConfigError(f"{where}: expected a positive scale, got {scale}")
    if scale == 1 and offset == 0:
        kind = "identity"
    elif _is_integer(scale) and _is_integer(offset):
        kind = "int"
        scale, offset = int(scale), int(offset)
    else:
        kind = "linear"
    tol = abs(scale) * 1e-6  # cantools' range tolerance on encode
    bits_lo = -(1 << (length - 1)) if signed else 0
    bits_hi = (1 << (length - 1)) - 1 if signed else (1 << length) - 1
    raw_lo = round((minimum - tol - offset) / scale)
    raw_hi = round((maximum + tol - offset) / scale)
    if raw_lo < bits_lo or raw_hi > bits_hi:
        raise ConfigError(
            f"{where}: [{minimum}|{maximum}] needs raw {raw_lo}..{raw_hi}, "
            f"which does not fit in {length} bits ({bits_lo}..{bits_hi})"
        )
    choices = {str(name): int(raw) for raw, name in sd["choices"] or ()}
    return _SignalSpec(
        name=sd["name"],
        start=start // 8,
        fmt=_FMT[(length, signed)],
        scale=scale,
        offset=offset,
        minimum=float(minimum),
        maximum=float(maximum),
        raw_lo=raw_lo,
        raw_hi=raw_hi,
        kind=kind,
        choices=choices,
    )


def _struct_for(path: Path, name: str, length: int, signals: list[_SignalSpec]) -> struct.Struct:
    fmt, pos = "<", 0
    for s in sorted(signals, key=lambda s: s.start):
        if s.start < pos:
            raise ConfigError(f"{path}: message {name}: signal {s.name} overlaps the previous one")
        fmt += "x" * (s.start - pos) + s.fmt
        pos = s.start + struct.calcsize("<" + s.fmt)
    if pos > length:
        raise ConfigError(f"{path}: message {name}: signals need {pos} bytes, DLC is {length}")
    fmt += "x" * (length - pos)
    return struct.Struct(fmt)


def _raw_expr(s: _SignalSpec, i: int) -> str:
    """Source of cantools' physical -> raw conversion for signal ``i`` (value in ``v{i}``)."""
    if s.kind == "identity":
        return f"_round(v{i})"
    return f"_round((v{i} - of{i}) / sc{i})"


def _generate(
    spec_name: str,
    frame_id: int,
    length: int,
    signals: list[_SignalSpec],
    st: struct.Struct,
    fail_encode: Callable[..., Any],
    fail_decode: Callable[..., Any],
) -> tuple[Callable, Callable, Callable]:
    """Generate straight-line encode, decode and transcode (= decode(encode(s))) functions for one
    message (no loops, no lookups)."""
    order = sorted(signals, key=lambda s: s.start)
    ns: dict[str, Any] = {
        "pack": st.pack,
        "unpack": st.unpack,
        "fail_e": fail_encode,
        "fail_d": fail_decode,
        "_round": round,
        "_len": len,
        "_str": str,
    }
    enc = ["def encode(s):"]
    packed = []
    for i, s in enumerate(order):
        ns[f"lo{i}"] = s.minimum - abs(s.scale) * 1e-6
        ns[f"hi{i}"] = s.maximum + abs(s.scale) * 1e-6
        ns[f"sc{i}"], ns[f"of{i}"] = s.scale, s.offset
        enc.append(f"    v{i} = s[{s.name!r}]")
        if s.choices:
            ns[f"ch{i}"] = dict(s.choices)
            enc.append(f"    if v{i}.__class__ is not int and v{i}.__class__ is not float: v{i} = ch{i}[_str(v{i})]")
        if s.choices:
            # cantools skips the range check when the raw value is in the value table
            ns[f"chv{i}"] = frozenset(s.choices.values())
            enc.append(
                f"    if not (lo{i} <= v{i} <= hi{i}) and not (v{i} == v{i} and -1e300 < v{i} < 1e300 "
                f"and {_raw_expr(s, i)} in chv{i}): fail_e({i}, v{i})"
            )
        else:
            enc.append(f"    if not (lo{i} <= v{i} <= hi{i}): fail_e({i}, v{i})")
        if s.kind == "identity":
            packed.append(f"_round(v{i})")
        elif s.kind == "int":
            # cantools' LinearIntegerConversion: exact quotient when it divides, else true division
            enc.append(f"    q{i}, r{i} = divmod(v{i} - of{i}, sc{i})")
            enc.append(f"    r{i} = q{i} if r{i} == 0 else (v{i} - of{i}) / sc{i}")
            packed.append(f"_round(r{i})")
        else:
            packed.append(f"_round((v{i} - of{i}) / sc{i})")
    enc.append(f"    return pack({', '.join(packed)})")

    dec = [
        "def decode(d):",
        f"    if _len(d) != {length}: fail_d('bad_dlc', d)",
        f"    {', '.join(f'r{i}' for i in range(len(order)))}{',' if len(order) == 1 else ''} = unpack(d)",
    ]

    def value(i: int, s: _SignalSpec, raw: str) -> str:  # cantools' raw -> physical conversion
        if s.kind == "identity":
            return f"{s.name!r}: {raw}"
        if s.kind == "int":
            return f"{s.name!r}: {raw} * {s.scale!r} + {s.offset!r}"
        return f"{s.name!r}: {raw} * sc{i} + of{i}"

    for i, s in enumerate(order):
        dec.append(f"    if not ({s.raw_lo} <= r{i} <= {s.raw_hi}): fail_d('out_of_range', d, {i}, r{i})")
    dec.append(f"    return {{{', '.join(value(i, s, f'r{i}') for i, s in enumerate(order))}}}")

    # decode(encode(s)) without the bytes: encode's checks and raw values, decode's range check on
    # them (any raw outside it takes the clear path: pack, then decode, to fail exactly as they do),
    # decode's values from the raw ones (pack then unpack of an in-range raw value is the identity)
    raws = [f"w{i}" for i in range(len(order))]
    trans = ["def transcode(s):", *enc[1:-1]]  # encode but its return
    trans += [f"    {w} = {p}" for w, p in zip(raws, packed)]
    in_range = " and ".join(f"{s.raw_lo} <= w{i} <= {s.raw_hi}" for i, s in enumerate(order))
    trans.append(f"    if not ({in_range}): return decode(pack({', '.join(raws)}))")
    trans.append(f"    return {{{', '.join(value(i, s, f'w{i}') for i, s in enumerate(order))}}}")
    src = "\n".join(enc) + "\n\n" + "\n".join(dec) + "\n\n" + "\n".join(trans) + "\n"
    exec(compile(src, f"<can_codec {spec_name}>", "exec"), ns)  # noqa: S102 - generated from the DBC
    return ns["encode"], ns["decode"], ns["transcode"]


# --------------------------------------------------------------------------- codec


class MessageFunctions(NamedTuple):
    """One message's generated functions (CanCodec.message_functions)."""

    frame_id: int
    encode: Callable[[Mapping[str, Any]], bytes]  # physical values -> payload
    decode: Callable[[bytes], dict[str, float]]  # payload -> physical values (strict)
    transcode: Callable[[Mapping[str, Any]], dict[str, float]]  # = decode(encode(s)): the quantisation


@dataclass(frozen=True)
class _Built:
    """What CanCodec._build makes of a DBC (immutable: specs and generated functions)."""

    bitrate: int
    udp_group: str
    nodes: Mapping[str, tuple[int, float]]
    by_name: Mapping[str, _MessageSpec]


#: (resolved DBC path, SHA-256 of its bytes) -> its _Built: a process builds a DBC once (a campaign
#: or a benchmark makes a codec per run)
_BUILT: dict[tuple[str, str], _Built] = {}


def _check_canopen_ids(path: Path, nodes: Mapping[str, tuple[int, float]], by_name: Mapping[str, _MessageSpec]) -> None:
    """The CANopen scheme of the DBC: HEARTBEAT_<NODE> = 0x700+id, EMCY_<NODE> = 0x080+id."""
    for node, (nid, _) in nodes.items():
        for prefix, base in (("HEARTBEAT_", 0x700), ("EMCY_", 0x080)):
            spec = by_name.get(prefix + node.upper())
            if spec is not None and spec.frame_id != base + nid:
                raise ConfigError(
                    f"{path}: {spec.name}: expected id 0x{base + nid:03X} (0x{base:03X} + NodeId {nid}), "
                    f"got 0x{spec.frame_id:03X}"
                )


class CanCodec:
    """Encode/decode Snorkel frames against the DBC; every id, rate and scale comes from it.

    Args:
        dbc_path: a DBC file; default the packaged ``configs/can/snorkel.dbc``.

    Raises:
        ConfigError: the DBC is missing, unparsable or uses a layout the fast path
            does not support (the message names the file, message and signal).
    """

    def __init__(self, dbc_path: str | Path | None = None) -> None:
        self.path = Path(dbc_path) if dbc_path is not None else default_dbc_path()
        key = (str(self.path.resolve()), dbc_description.digest(self.path))
        built = _BUILT.get(key)  # this DBC, byte for byte, already built in this process
        if built is None:
            built = _BUILT[key] = self._build(dbc_description.load(self.path))  # parsed, or its cache
        self.bitrate: int = built.bitrate
        self.udp_group: str = built.udp_group
        self._nodes: dict[str, tuple[int, float]] = dict(built.nodes)
        self._by_name: dict[str, _MessageSpec] = dict(built.by_name)
        self._by_id: dict[int, _MessageSpec] = {s.frame_id: s for s in built.by_name.values()}
        self._enc: dict[str, Callable[[Mapping[str, Any]], bytes]] = {n: s.encode for n, s in built.by_name.items()}
        self._dec: dict[int, tuple[str, Callable[[bytes], dict[str, float]]]] = {
            s.frame_id: (n, s.decode) for n, s in built.by_name.items()
        }

    def _build(self, desc: dbc_description.Description) -> _Built:
        """Specs and generated functions of every message of the DBC's description, checked."""
        nodes: dict[str, tuple[int, float]] = {}
        for node in desc["nodes"]:
            name = node["name"]
            if node["NodeId"] is None:
                raise ConfigError(f'{self.path}: node {name}: expected a NodeId attribute (BA_ "NodeId" BU_ ...)')
            period_ms = node["HeartbeatPeriodMs"]
            if not period_ms:
                raise ConfigError(f"{self.path}: node {name}: expected a HeartbeatPeriodMs attribute > 0")
            nodes[name] = (int(node["NodeId"]), float(period_ms) / 1000.0)
        by_name: dict[str, _MessageSpec] = {}
        for m in desc["messages"]:
            name, frame_id, length = m["name"], m["frame_id"], m["length"]
            if m["is_extended_frame"] or m["is_fd"]:
                raise ConfigError(f"{self.path}: message {name}: only CAN 2.0A standard frames are supported")
            sigs = [_signal_spec(self.path, name, s) for s in m["signals"]]
            st = _struct_for(self.path, name, length, sigs)
            order = sorted(sigs, key=lambda s: s.start)
            enc, dec, trans = _generate(
                name,
                frame_id,
                length,
                sigs,
                st,
                self._encode_failer(name, order),
                self._decode_failer(name, frame_id, length, order),
            )
            cyc = m["cycle_time"]
            spec = _MessageSpec(
                name,
                frame_id,
                length,
                tuple(m["senders"]),
                cyc / 1000.0 if cyc else None,
                tuple(order),
                st,
                enc,
                dec,
                trans,
            )
            by_name[name] = spec
        _check_canopen_ids(self.path, nodes, by_name)
        bitrate = int(desc["Baudrate"]) if desc["Baudrate"] is not None else 500_000
        group = str(desc["SnorkelUdpGroup"]) if desc["SnorkelUdpGroup"] is not None else "239.74.163.2"
        return _Built(bitrate, group, nodes, by_name)

    # -- failure paths (kept out of the generated fast path) ---------------

    @staticmethod
    def _encode_failer(name: str, order: list[_SignalSpec]) -> Callable[[int, Any], None]:
        def fail(i: int, value: Any) -> None:
            s = order[i]
            what = "NaN" if isinstance(value, float) and math.isnan(value) else repr(value)
            raise FrameError(
                f"cannot encode {name}.{s.name}: expected a value in [{s.minimum}, {s.maximum}], got {what}",
                "out_of_range",
            )

        return fail

    @staticmethod
    def _decode_failer(name: str, frame_id: int, length: int, order: list[_SignalSpec]) -> Callable[..., None]:
        def fail(kind: str, data: bytes, i: int = -1, raw: int = 0) -> None:
            if kind == "bad_dlc":
                raise FrameError(
                    f"frame 0x{frame_id:03X} ({name}): expected DLC {length}, got {len(data)}", kind, frame_id
                )
            s = order[i]
            phys = raw * s.scale + s.offset
            raise FrameError(
                f"frame 0x{frame_id:03X} ({name}): signal {s.name} raw {raw} ({phys:g}) outside "
                f"[{s.minimum}, {s.maximum}] (raw {s.raw_lo}..{s.raw_hi})",
                kind,
                frame_id,
            )

        return fail

    # -- lookups -----------------------------------------------------------

    def _spec(self, message_name: str) -> _MessageSpec:
        try:
            return self._by_name[message_name]
        except KeyError:
            raise FrameError(
                f"expected a message name in {sorted(self._by_name)}, but got {message_name!r}", "unknown_message"
            ) from None

    def frame_id(self, message_name: str) -> int:
        """CAN id of a message."""
        return self._spec(message_name).frame_id

    def message_name(self, frame_id: int) -> str:
        """Message name of a CAN id; FrameError(kind="unknown_id") when the DBC has none."""
        try:
            return self._by_id[frame_id].name
        except KeyError:
            raise FrameError(f"unknown frame id 0x{frame_id:03X}", "unknown_id", frame_id) from None

    def message_names(self) -> list[str]:
        return list(self._by_name)

    def length(self, message_name: str) -> int:
        """DLC of a message in bytes."""
        return self._spec(message_name).length

    def signal_names(self, message_name: str) -> list[str]:
        return [s.name for s in self._spec(message_name).signals]

    def signal_range(self, message_name: str, signal_name: str) -> tuple[float, float]:
        """Physical [minimum, maximum] of a signal."""
        for s in self._spec(message_name).signals:
            if s.name == signal_name:
                return s.minimum, s.maximum
        raise FrameError(
            f"{message_name}: expected a signal in {self.signal_names(message_name)}, got {signal_name!r}",
            "missing_signal",
        )

    def signal_scale(self, message_name: str, signal_name: str) -> float:
        """Quantum (scale factor) of a signal, physical units per raw count."""
        for s in self._spec(message_name).signals:
            if s.name == signal_name:
                return float(s.scale)
        raise FrameError(
            f"{message_name}: expected a signal in {self.signal_names(message_name)}, got {signal_name!r}",
            "missing_signal",
        )

    def choices(self, message_name: str, signal_name: str) -> dict[int, str]:
        """Value table of a signal (raw -> name), e.g. the heartbeat state."""
        for s in self._spec(message_name).signals:
            if s.name == signal_name:
                return {v: k for k, v in s.choices.items()}
        return {}

    def node_id(self, node_name: str) -> int:
        """CANopen node id of a board (DBC node attribute NodeId)."""
        try:
            return self._nodes[node_name][0]
        except KeyError:
            raise ConfigError(
                f"{self.path}: expected a node name in {sorted(self._nodes)}, but got {node_name!r}"
            ) from None

    def node_names(self) -> list[str]:
        return list(self._nodes)

    def heartbeat_period_s(self, node_name: str) -> float:
        """Heartbeat period of a node in seconds (DBC node attribute HeartbeatPeriodMs)."""
        self.node_id(node_name)
        return self._nodes[node_name][1]

    def cycle_time_s(self, message_name: str) -> float | None:
        """Cycle time in seconds (GenMsgCycleTime), None for event-driven frames (EMCY)."""
        return self._spec(message_name).cycle_time_s

    def messages_sent_by(self, node_name: str) -> list[str]:
        """Names of the messages a node transmits, in DBC order."""
        self.node_id(node_name)
        return [m.name for m in self._by_name.values() if node_name in m.senders]

    def frame_ids_sent_by(self, node_name: str) -> frozenset[int]:
        """Ids a node transmits: what a udp handle of that node drops when it hears itself."""
        return frozenset(self._by_name[n].frame_id for n in self.messages_sent_by(node_name))

    # -- encode / decode -----------------------------------------------------

    def encode(self, message_name: str, signals: Mapping[str, Any]) -> bytes:
        """Physical values -> frame payload (rounded to the nearest raw count, as cantools).

        Raises:
            FrameError: unknown message, missing signal, or a value that is NaN,
                infinite or outside the signal's [minimum, maximum].
        """
        try:
            return self._enc[message_name](signals)
        except KeyError as err:
            if message_name not in self._enc:
                self._spec(message_name)
            raise FrameError(
                f"cannot encode {message_name}: missing signal {err.args[0]!r} "
                f"(expected {self.signal_names(message_name)})",
                "missing_signal",
            ) from None
        except (TypeError, OverflowError, struct.error) as err:
            raise FrameError(f"cannot encode {message_name}: {err}", "out_of_range") from err

    def message_functions(self, message_name: str) -> MessageFunctions:
        """The generated functions of one message themselves, for a loop that moves many frames of
        known messages (hil.runner) without a lookup per frame.

        They check exactly what :meth:`encode` and :meth:`decode` check (they are what those call),
        but a missing signal or a value of the wrong type comes out of ``encode`` / ``transcode`` as a
        bare KeyError / TypeError / OverflowError / struct.error: the caller then calls :meth:`encode`
        with the same arguments for the FrameError that names the message and signal.
        """
        spec = self._spec(message_name)
        return MessageFunctions(spec.frame_id, spec.encode, spec.decode, spec.transcode)

    def decode(self, frame_id: int, data: bytes) -> tuple[str, dict[str, float]]:
        """Frame -> (message name, physical values), strictly.

        Raises:
            FrameError: ``.kind`` "unknown_id", "bad_dlc" (longer or shorter than the
                DBC length) or "out_of_range" (raw value outside [minimum, maximum]).
        """
        try:
            name, dec = self._dec[frame_id]
        except KeyError:
            raise FrameError(
                f"unknown frame id 0x{frame_id:03X} ({len(data)} bytes)"
                if isinstance(frame_id, int)
                else f"unknown frame id {frame_id!r}",
                "unknown_id",
                frame_id if isinstance(frame_id, int) else None,
            ) from None
        return name, dec(data)

    def quantise(self, message_name: str, signals: Mapping[str, Any]) -> dict[str, float]:
        """The board's quantisation: ``decode(encode(...))`` values for one message."""
        spec = self._spec(message_name)
        return spec.decode(self.encode(message_name, signals))

    # -- bus load -------------------------------------------------------------

    def nominal_rates_per_s(self) -> dict[int, float]:
        """Frames per second per id from the DBC cycle times (event frames count 0)."""
        return {m.frame_id: (1.0 / m.cycle_time_s if m.cycle_time_s else 0.0) for m in self._by_name.values()}

    def bus_load_percent(
        self,
        rates_per_s: Mapping[int, float] | Mapping[str, float] | None = None,
        bitrate: int | None = None,
        worst_case_stuffing: bool = True,
    ) -> float:
        """Bus load (%): see the module function :func:`bus_load_percent`; default the DBC's rates."""
        return bus_load_percent(
            self.nominal_rates_per_s() if rates_per_s is None else rates_per_s,
            bitrate,
            codec=self,
            worst_case_stuffing=worst_case_stuffing,
        )


# --------------------------------------------------------------------------- bus load


def frame_bits(dlc: int, worst_case_stuffing: bool = True) -> int:
    """Bits on the wire for one CAN 2.0A (11-bit id) data frame with ``dlc`` bytes.

    Unstuffed: SOF 1 + id 11 + RTR 1 + IDE 1 + r0 1 + DLC 4 + data 8n + CRC 15
    + CRC delimiter 1 + ACK 2 + EOF 7 + intermission 3 = 47 + 8n.  Stuffing
    applies to the 34 + 8n bits from SOF to the end of the CRC; the worst case
    is floor((34 + 8n - 1) / 4) stuff bits (Davis, Burns, Bril, Lukkien 2007),
    giving 135 bits for 8 bytes.
    """
    if not 0 <= dlc <= 8:
        raise FrameError(f"expected a CAN 2.0 DLC in 0..8, got {dlc}", "bad_dlc")
    bits = 47 + 8 * dlc
    if worst_case_stuffing:
        bits += (34 + 8 * dlc - 1) // 4
    return bits


def bus_load_percent(
    frames_per_s: Mapping[int, float] | Mapping[str, float],
    bitrate: int | None = None,
    *,
    codec: CanCodec | None = None,
    worst_case_stuffing: bool = True,
) -> float:
    """Bus load in percent of ``bitrate`` for the given frame rates.

    Args:
        frames_per_s: frame id or message name -> frames per second; each frame's
            size comes from its DBC length through :func:`frame_bits` (CAN 2.0A,
            worst-case stuffing unless told otherwise).  An id the DBC does not
            know counts as an 8-byte frame (the worst case).
        bitrate: bit/s; default the DBC's ``Baudrate`` attribute (500 kbit/s).
        codec: the codec whose DBC gives the lengths; default the packaged DBC.
    """
    codec = codec or _default_codec()
    bitrate = codec.bitrate if bitrate is None else bitrate
    if bitrate <= 0:
        raise ConfigError(f"bitrate: expected > 0 bit/s, got {bitrate}")
    total = 0.0
    for key, rate in frames_per_s.items():
        if isinstance(key, str):
            dlc = codec.length(key)
        else:
            spec = codec._by_id.get(key)
            dlc = spec.length if spec is not None else 8
        total += float(rate) * frame_bits(dlc, worst_case_stuffing)
    return 100.0 * total / bitrate


_DEFAULT: CanCodec | None = None


def _default_codec() -> CanCodec:
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = CanCodec()
    return _DEFAULT


# --------------------------------------------------------------------------- counters


class BadFrameCounter:
    """Counts dropped frames per :class:`FrameError` kind (and any other kind given)."""

    def __init__(self) -> None:
        self.counts: dict[str, int] = dict.fromkeys(FRAME_ERROR_KINDS, 0)

    def count(self, err_or_kind: FrameError | str) -> None:
        kind = err_or_kind if isinstance(err_or_kind, str) else getattr(err_or_kind, "kind", "other")
        self.counts[kind] = self.counts.get(kind, 0) + 1

    add = count

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def as_dict(self) -> dict[str, int]:
        return dict(self.counts)

    def __repr__(self) -> str:
        return f"BadFrameCounter({self.counts}, total={self.total})"
