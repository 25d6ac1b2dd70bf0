"""`snorkel-hil sil [SCENARIO]`: the vehicle software in the loop, no CAN bus (hil/vehicle_sil.py).

    snorkel-hil sil sine-yaw-demo --vehicle-id demo --link-listen tcp/127.0.0.1:7447 [--station]
    snorkel-hil station --vehicle demo --connect tcp/127.0.0.1:7447

The world runs in the vehicle's process; the vehicle's link, commands, failsafe and snapshot are
those of `snorkel-hil vehicle`.  Prints one `sil vehicle ID on ENDPOINT` line when the link is up,
then steps in real time (x --rate) until SIGTERM / Ctrl-C.
"""

from __future__ import annotations

import argparse
import signal
import threading

from hil.commands.common import control_period_arg, number, rate_hz_arg, seed_arg


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", default="sine-yaw-demo", metavar="SCENARIO")
    p.add_argument("--controller", default=None, help="'afsm' for all DOFs, or e.g. 'yaw=afsm' (others PI)")
    p.add_argument("--seed", type=seed_arg, default=None)
    p.add_argument("--vehicle-id", required=True)
    p.add_argument("--link-listen", required=True, metavar="ENDPOINT", help="e.g. tcp/127.0.0.1:7447")
    p.add_argument(
        "--station",
        action="store_true",
        help="a station takes part: start disarmed, failsafe on link loss (default: armed)",
    )
    p.add_argument("--telemetry-hz", type=rate_hz_arg, default=None, help="default: every control step")
    p.add_argument("--control-period", type=control_period_arg, default=None, metavar="S", help="e.g. 0.02")
    p.add_argument("--rate", type=number(0.0, 1000.0, lo_open=True), default=1.0, help="x real time (default 1)")


def run(args: argparse.Namespace) -> int:
    from hil.errors import ConfigError
    from hil.vehicle_sil import SilVehicle

    if not args.rate > 0:
        raise ConfigError(f"--rate: expected a number > 0, but got {args.rate}")
    from hil.commands.common import command_line_names

    with command_line_names():  # scenario, controller or --link-listen refused (wildcard, LAN): usage
        sil = SilVehicle(
            args.vehicle_id,
            args.link_listen,
            scenario=args.scenario,
            controllers=args.controller,
            seed=args.seed,
            station_mode=args.station,
            telemetry_hz=args.telemetry_hz,
            control_period_s=args.control_period,
        )
    stop = threading.Event()
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, lambda *_: stop.set())
    sil.start(args.rate)
    print(f"sil vehicle {args.vehicle_id} on {args.link_listen}", flush=True)
    try:
        while not stop.wait(0.5):
            sil.check()
    finally:
        sil.stop()
    return 0
