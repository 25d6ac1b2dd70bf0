"""`snorkel-hil run SCENARIO`: one scenario, metrics as a table or JSON."""
from __future__ import annotations

import argparse
import json
import sys

from hil.commands.common import add_run_arguments, metrics_table


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_run_arguments(p)
    p.add_argument("--transport", choices=("inproc", "lockstep", "realtime"), default="inproc")
    p.add_argument("--bus", choices=("auto", "vcan", "udp"), default="auto")
    p.add_argument("--log", default=None, metavar="PATH", help="record the run to an MCAP file")


def run(args: argparse.Namespace) -> int:
    from hil.runner import Bench, result_json, run_inproc

    bench = Bench.load(args.scenario, args.controller, args.plant, args.seed)
    if args.transport == "inproc":
        record, info = run_inproc(bench)
    else:
        from hil.transport.bus_run import run_over_bus

        record, info = run_over_bus(bench, args.transport, args.bus, argv=sys.argv[1:])
    result = result_json(bench, record, info, measured=args.measured)
    print(json.dumps(result, indent=2) if args.json else metrics_table(result))
    return 0
