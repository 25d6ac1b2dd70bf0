"""`snorkel-hil run SCENARIO`: one scenario, metrics as a table or JSON."""

from __future__ import annotations

import argparse
import json
import sys

from hil.commands.common import add_run_arguments, load_bench, metrics_table


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_run_arguments(p)
    p.add_argument("--transport", choices=("inproc", "lockstep", "realtime"), default="inproc")
    p.add_argument("--bus", choices=("auto", "vcan", "udp"), default="auto")
    p.add_argument(
        "--external-nodes",
        default="",
        metavar="NODE,...",
        help="bus transports: run these sensor boards as `snorkel-hil node NAME` processes",
    )
    p.add_argument(
        "--log",
        default=None,
        metavar="PATH",
        help="record the run to this MCAP file (hil/run_log.py; exit 1 if it could not be written)",
    )


def _run_bus(args: argparse.Namespace) -> int:
    """`--transport lockstep|realtime`: start world and vehicle first (they need only these
    arguments) and load the bench here while they start up."""
    from hil.transport.bus_run import run_over_bus

    child = [args.scenario] + [
        a
        for k, v in (("--controller", args.controller), ("--plant", args.plant), ("--seed", args.seed))
        if v is not None
        for a in (k, str(v))
    ]

    def load():
        return load_bench(args)

    record, info = run_over_bus(
        load,
        args.transport,
        args.bus,
        argv=sys.argv[1:],
        child_args=child,
        external_nodes=[n for n in args.external_nodes.split(",") if n],
        launch="fork",  # this process is single-threaded here: the sides start from its imports
    )
    from hil.runner import result_json

    result = result_json(info.pop("bench"), record, info, measured=args.measured)
    print(json.dumps(result, indent=2) if args.json else metrics_table(result))
    return 0


def run(args: argparse.Namespace) -> int:
    if args.transport != "inproc" and not args.log:
        return _run_bus(args)
    from hil.runner import result_json, run_inproc

    bench = load_bench(args)
    log_ok = True
    if args.transport == "inproc" and args.log:
        from hil.run_log import InprocLog

        log = InprocLog(bench, args.log)
        info = None
        try:
            record, info = run_inproc(bench, on_output=log.on_output, on_frame=log.on_frame)
        finally:
            log.close(info)
        log_ok = log.ok
    elif args.transport == "inproc":
        record, info = run_inproc(bench)
    else:  # a bus transport with --log (without --log, _run_bus above)
        from drivers import netns
        from drivers.bus import resolve_kind
        from hil.bench_run import RecordedBusRun

        kind = resolve_kind(args.bus)
        if kind == "udp":
            netns.enter_private_netns_or_reexec(sys.argv[1:])
        rb = RecordedBusRun(bench, args.transport, kind, args.log)
        record, info = rb.run()
        log_ok = rb.log_ok
    result = result_json(bench, record, info, measured=args.measured)
    print(json.dumps(result, indent=2) if args.json else metrics_table(result))
    return 0 if log_ok else 1  # the run completed; the log (error on stderr) did not
