"""`snorkel-hil candump`: print the frames on the bench's CAN bus, decoded with the DBC on --decode.

For a udp bus the command first enters a private network namespace (see
drivers/netns.py): with ``--netns NAME`` the named one shared with the bench's
other processes (``ip netns exec NAME``), otherwise an anonymous one of its own
(``unshare --net``), which only hears processes started inside it.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from typing import Any

from hil.commands.common import integer, number, port_arg


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from drivers.bus import BUS_KINDS, default_bus_kind

    parser.add_argument(
        "--bus",
        choices=BUS_KINDS,
        default=default_bus_kind(),
        help="transport (default $SNORKEL_BUS or auto: vcan0 if present, else udp)",
    )
    parser.add_argument("--channel", help="SocketCAN interface or udp multicast group (default vcan0 / can0 / DBC)")
    parser.add_argument("--port", type=port_arg, help="udp port of the run (default $SNORKEL_UDP_PORT)")
    parser.add_argument("--netns", metavar="NAME", help="run in the named network namespace NAME (ip netns)")
    parser.add_argument(
        "--allow-lan",
        action="store_true",
        help="open a udp bus outside a private namespace (frames may leave the machine)",
    )
    parser.add_argument("--decode", action="store_true", help="decode frames with the DBC")
    parser.add_argument("-n", "--count", type=integer(0), default=0, metavar="COUNT", help="stop after COUNT frames")
    parser.add_argument(
        "--timeout",
        type=number(0.0, 1e6),
        default=0.0,
        metavar="S",
        help="stop after S seconds without a frame (default: never)",
    )


def _reexec_argv(args: argparse.Namespace, kind: str) -> list[str]:
    argv = ["candump", "--bus", kind]
    for flag, value in (("--channel", args.channel), ("--port", args.port), ("--netns", args.netns)):
        if value is not None:
            argv += [flag, str(value)]
    if args.decode:
        argv.append("--decode")
    if args.count:
        argv += ["-n", str(args.count)]
    if args.timeout:
        argv += ["--timeout", str(args.timeout)]
    if args.debug:
        argv.append("--debug")
    return argv


def format_frame(msg: Any, transport: str, codec: Any = None, counter: Any = None) -> str:
    """One line per frame: transport, id, [dlc], data bytes, and on decode the message and its signals."""
    data = bytes(msg.data)
    line = (
        f"{msg.timestamp:17.6f}  {transport:>4}  {msg.arbitration_id:03X}   [{len(data)}]  {data.hex(' ').upper():<23}"
    )
    if codec is not None:
        from drivers.can_codec import FrameError

        try:
            name, values = codec.decode(msg.arbitration_id, data)
        except FrameError as err:
            if counter is not None:
                counter.count(err)
            return f"{line}  !{err.kind}: {err}"
        parts = []
        for k, v in values.items():
            label = codec.choices(name, k).get(v) if isinstance(v, int) else None
            parts.append(f"{k}={label or (v if isinstance(v, int) else f'{v:.6g}')}")
        line += f"  {name} " + " ".join(parts)
    return line


def run(args: argparse.Namespace) -> int:
    from drivers import netns
    from drivers.bus import BusHandle, resolve_kind

    kind = resolve_kind(args.bus, args.channel)
    if kind == "udp" and not args.allow_lan:
        argv = _reexec_argv(args, kind)
        if args.netns:
            netns.reexec_in_named_netns(args.netns, argv)
        else:
            if not netns.in_private_netns():
                print(
                    "candump: entering a private network namespace of its own: only processes started in it "
                    "are heard (use --netns NAME to share one with the bench)",
                    file=sys.stderr,
                    flush=True,
                )
            netns.enter_private_netns_or_reexec(argv)
    codec = counter = None
    if args.decode:
        from drivers.can_codec import BadFrameCounter, CanCodec

        codec, counter = CanCodec(), BadFrameCounter()

    def _term(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _term)
    n = 0
    with BusHandle(kind, args.channel, args.port, allow_lan=args.allow_lan) as bus:
        where = f"port {args.port}" if kind == "udp" else (args.channel or "")
        print(f"candump: listening on {bus.transport} {where}".rstrip(), file=sys.stderr, flush=True)
        last = time.monotonic()
        try:
            while not args.count or n < args.count:
                msg = bus.recv(0.2)
                if msg is None:
                    if args.timeout and time.monotonic() - last > args.timeout:
                        break
                    continue
                last = time.monotonic()
                n += 1
                print(format_frame(msg, bus.transport, codec, counter), flush=True)
        except KeyboardInterrupt:
            pass
    if counter is not None and counter.total:
        print(f"candump: {n} frames, bad frames {counter.as_dict()}", file=sys.stderr)
    return 0
