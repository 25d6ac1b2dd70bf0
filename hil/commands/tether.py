"""`snorkel-hil tether`: run the tether emulator between a station and a vehicle.

    snorkel-hil tether --listen tcp/127.0.0.1:7448 --forward tcp/127.0.0.1:7447 \
        [--latency-ms 100 --jitter-ms 10 --bandwidth-kbit-s 1000 --loss 0.05] \
        [--control 7449] [--schedule 5:cut,8:restore] [--allow-lan]

The station connects to --listen, the tether connects on to the vehicle's
--forward.  With --control PORT a line-based socket on 127.0.0.1:PORT takes
`cut`, `cut reset`, `restore`, `set key=value ...`, `stats` and `quit`.
"""

from __future__ import annotations

import argparse
import threading

from drivers.errors import ConfigError
from drivers.link.impairment import Impairment, parse_schedule
from drivers.link.tether import Tether
from drivers.link.tether_control import ControlServer
from hil.commands.common import command_line_names, integer, number, seed_arg


def _schedule_arg(text: str) -> list[tuple[float, str]]:
    try:
        return parse_schedule(text)
    except ConfigError as err:
        raise argparse.ArgumentTypeError(str(err).removeprefix("--schedule: ")) from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--listen", required=True, help="locator the station connects to, e.g. tcp/127.0.0.1:7448")
    parser.add_argument("--forward", required=True, help="the vehicle's locator, e.g. tcp/127.0.0.1:7447")
    parser.add_argument("--latency-ms", type=number(0.0, 60_000.0), default=0.0)
    parser.add_argument("--jitter-ms", type=number(0.0, 60_000.0), default=0.0)
    parser.add_argument("--bandwidth-kbit-s", type=number(1.0, 10_000_000.0), default=None)
    parser.add_argument(
        "--loss",
        type=number(0.0, 1.0),
        default=0.0,
        help="UDP: datagram loss probability; TCP: probability that a chunk stalls for --stall-ms",
    )
    parser.add_argument("--stall-ms", type=number(0.0, 60_000.0), default=200.0)
    parser.add_argument(
        "--reset-rate-hz", type=number(0.0, 100.0), default=0.0, help="TCP: random connection resets per second"
    )
    parser.add_argument(
        "--control", type=integer(0, 65535), default=None, metavar="PORT", help="control socket on 127.0.0.1:PORT"
    )
    parser.add_argument(
        "--schedule", type=_schedule_arg, default=[], help="comma list of T_S:ACTION (cut | cut reset | restore)"
    )
    parser.add_argument(
        "--allow-lan",
        action="store_true",
        help="let --listen be a wildcard or non-loopback address (other machines can then "
        "reach the vehicle's link through this tether; README 'Network exposure')",
    )
    parser.add_argument("--seed", type=seed_arg, default=None, help="seed of the impairment model (>= 0)")


def run(args: argparse.Namespace) -> int:
    with command_line_names():  # an impairment out of range or a malformed locator: usage
        imp = Impairment(
            latency_ms=args.latency_ms,
            jitter_ms=args.jitter_ms,
            bandwidth_kbit_s=args.bandwidth_kbit_s,
            loss=args.loss,
            stall_ms=args.stall_ms,
            reset_rate_hz=args.reset_rate_hz,
        )
        tether = Tether(
            args.listen, args.forward, imp, seed=args.seed, schedule=args.schedule, allow_lan=args.allow_lan
        )
    quit_ = threading.Event()
    with tether:
        line = f"tether: {tether.endpoint} -> {tether.forward}"
        if args.control is not None:
            ctl = ControlServer(tether, port=args.control)
            ctl.on_quit = quit_.set
            line += f", control 127.0.0.1:{ctl.start()}"
        print(line, flush=True)
        while not quit_.wait(0.2):
            tether.check()
    return 0
