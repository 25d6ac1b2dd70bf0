"""`snorkel-hil station [--vehicle ID] [--connect ENDPOINT] [--secrets DIR]`: the operator TUI.

Connects (as a Zenoh peer, through the tether normally) to the vehicle's link and opens the
Textual station (station/app.py, docs/station.md).  With --secrets the link uses TLS and the
station's usrpwd identity from that bench-secrets folder (drivers/link/security.py).  With
--run-log every command the operator sends and its reply are also written to that MCAP (what
`snorkel-hil bench` joins into the run's log when the station ends).  With --measure-s S the app runs
headless, measures itself for S seconds after link-up (station/measure.py) and prints one JSON object
(what `snorkel-hil perf --suite tui` reads).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from drivers.cli_args import number


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vehicle", default="bench", metavar="ID", help="vehicle id (the key chunk in snorkel/<id>/...)")
    p.add_argument(
        "--connect",
        default="tcp/127.0.0.1:7448",
        metavar="ENDPOINT",
        help="endpoint to connect to: the tether's listen endpoint (tls/... with --secrets)",
    )
    p.add_argument("--secrets", default=None, metavar="DIR", help="bench secrets folder: TLS + station password")
    p.add_argument("--log-dir", default="logs", help="folder for station recordings (key l)")
    p.add_argument("--redraw-hz", type=number(0.0, 240.0, lo_open=True), default=12.0)
    p.add_argument(
        "--run-log",
        default=None,
        metavar="PATH",
        help="also write every command and its reply to this MCAP (the bench's run log part)",
    )
    p.add_argument(
        "--measure-s",
        type=number(0.0, 3600.0, lo_open=True),
        default=None,
        metavar="S",
        help="headless: measure the station for S s after link-up, print one JSON object (perf --suite tui)",
    )
    p.add_argument(
        "--link-wait-s",
        type=number(0.0, 3600.0),
        default=15.0,
        metavar="S",
        help="with --measure-s: how long to wait for the vehicle's telemetry",
    )


def run(args: argparse.Namespace) -> int:
    from drivers.errors import ConfigError, LogError, UsageError
    from drivers.link.config import LinkConfig
    from station.app import StationApp

    security = None
    if args.secrets is not None:
        from drivers.link.security import ensure_bench_secrets

        security = ensure_bench_secrets(args.secrets).for_role("station")
    try:  # a malformed or wildcard --connect, a bad --vehicle id: usage (exit 2)
        link = LinkConfig("station", args.vehicle, connect=(args.connect,), security=security)
    except ConfigError as err:
        raise UsageError(str(err)) from err
    if args.measure_s is not None:
        return _measure(args, link)
    run_log = None
    if args.run_log is not None:
        from drivers.recorder import Recorder, RecorderQueue

        def failed(err: LogError) -> None:
            print(f"error: {err}; the station goes on without recording its commands", file=sys.stderr, flush=True)

        try:
            run_log = RecorderQueue(
                Recorder(args.run_log, metadata={"station": {"vehicle_id": args.vehicle}}, on_error=failed)
            )
        except LogError as err:
            print(f"error: {err}; the station goes on without recording its commands", file=sys.stderr, flush=True)
    try:
        StationApp(args.vehicle, link=link, log_dir=args.log_dir, redraw_hz=args.redraw_hz, run_log=run_log).run()
    finally:
        if run_log is not None:
            run_log.close()
    return 0 if run_log is None or run_log.error is None else 1


def _measure(args: argparse.Namespace, link: Any) -> int:
    import asyncio
    import json

    from drivers.errors import UsageError
    from station.measure import measure

    if not args.measure_s > 0 or not args.link_wait_s > 0:
        raise UsageError(
            f"--measure-s / --link-wait-s: expected seconds > 0, but got {args.measure_s:g} / {args.link_wait_s:g}"
        )
    out = asyncio.run(measure(args.vehicle, link, args.measure_s, warmup_budget_s=args.link_wait_s))
    print(json.dumps(out), flush=True)
    return 0
