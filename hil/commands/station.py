"""`snorkel-hil station [--vehicle ID] [--connect ENDPOINT] [--secrets DIR]`: the operator TUI.

Connects (as a Zenoh peer, through the tether normally) to the vehicle's link and opens the
Textual station (station/app.py, docs/station.md).  With --secrets the link uses TLS and the
station's usrpwd identity from that bench-secrets folder (drivers/link/security.py).
"""
from __future__ import annotations

import argparse

from hil.commands.common import command_line_names, number


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vehicle", default="bench", metavar="ID", help="vehicle id (the key chunk in snorkel/<id>/...)")
    p.add_argument("--connect", default="tcp/127.0.0.1:7448", metavar="ENDPOINT",
                   help="endpoint to connect to: the tether's listen endpoint (tls/... with --secrets)")
    p.add_argument("--secrets", default=None, metavar="DIR", help="bench secrets folder: TLS + station password")
    p.add_argument("--log-dir", default="logs", help="folder for station recordings (key l)")
    p.add_argument("--redraw-hz", type=number(0.0, 240.0, lo_open=True), default=12.0)


def run(args: argparse.Namespace) -> int:
    from drivers.link.config import LinkConfig
    from station.app import StationApp

    security = None
    if args.secrets is not None:
        from drivers.link.security import ensure_bench_secrets

        security = ensure_bench_secrets(args.secrets).for_role("station")
    with command_line_names():  # a malformed or wildcard --connect, a bad --vehicle id: usage
        link = LinkConfig("station", args.vehicle, connect=(args.connect,), security=security)
    StationApp(args.vehicle, link=link, log_dir=args.log_dir, redraw_hz=args.redraw_hz).run()
    return 0
