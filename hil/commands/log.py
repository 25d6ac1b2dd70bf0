"""`snorkel-hil log info|check|recover|merge|export-can|metrics`: inspect and repair MCAP run logs."""

from __future__ import annotations

import argparse
import json
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from hil.errors import LogError, UsageError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="log_command", metavar="ACTION", required=True)

    p = sub.add_parser("info", help="channels, message counts, time span and run metadata")
    p.add_argument("log", type=Path, help="MCAP log")
    p.add_argument("--json", action="store_true", help="print a JSON object")

    p = sub.add_parser("check", help="report what a (damaged) log still holds; exit 1 if damaged")
    p.add_argument("log", type=Path, help="MCAP log")
    p.add_argument("--json", action="store_true", help="print a JSON object")

    p = sub.add_parser("recover", help="rewrite the readable part of a damaged log into a valid file")
    p.add_argument("log", type=Path, help="damaged MCAP log")
    p.add_argument("-o", "--output", type=Path, help="output file (default: LOG.recovered.mcap)")
    p.add_argument("--json", action="store_true", help="print a JSON object")

    p = sub.add_parser("merge", help="join two logs of one run (e.g. station + CAN side) by log time")
    p.add_argument("a", type=Path, help="first MCAP log")
    p.add_argument("b", type=Path, help="second MCAP log")
    p.add_argument("-o", "--output", type=Path, required=True, help="merged MCAP log to write")
    p.add_argument("--json", action="store_true", help="print the merged log's info as JSON")

    p = sub.add_parser("export-can", help="write the CAN frames with python-can's writers (replay with can.player)")
    p.add_argument("log", type=Path, help="MCAP log")
    p.add_argument("out", type=Path, help="output file")
    p.add_argument("--format", choices=("asc", "blf", "log"), help="default: from OUT's suffix")
    p.add_argument("--topic", help="CanFrame channel to export (default: every CanFrame channel)")

    p = sub.add_parser("metrics", help="recompute the run's metrics from the log (--json: as `run --json`)")
    p.add_argument("log", type=Path, help="MCAP log")
    p.add_argument("--json", action="store_true", help="print the same JSON object as `snorkel-hil run --json`")
    p.add_argument("--measured", action="store_true", help="errors from the vehicle's measured signals, not the truth")


def _t(ns: int | None) -> str:
    if ns is None:
        return "-"
    return datetime.fromtimestamp(ns / 1e9, tz=UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def _print_channels(channels: list[Any]) -> None:
    width = max((len(c.topic) for c in channels), default=5)
    for c in channels:
        print(f"  {c.topic:<{width}}  {c.message_count:>9}  {c.schema_name}")


def run(args: argparse.Namespace) -> int:
    from drivers import logread

    cmd = args.log_command
    if cmd == "info":
        from hil.log_telemetry import summary_line, telemetry_received

        inf = logread.info(args.log)
        telemetry = telemetry_received(inf)
        if args.json:
            out = inf.to_json()
            if telemetry is not None:
                out["telemetry"] = {k: {"in_log": a, "published": b} for k, (a, b) in telemetry.items()}
            print(json.dumps(out, indent=2))
            return 0
        print(f"{inf.path}: {inf.size_bytes} bytes, {'complete' if inf.complete else 'DAMAGED (no footer)'}")
        print(f"  library   {inf.library or '-'}")
        print(f"  span      {_t(inf.start_ns)} .. {_t(inf.end_ns)} ({inf.duration_s:.3f} s)")
        print(f"  messages  {inf.message_count} on {len(inf.channels)} channels")
        _print_channels(inf.channels)
        if telemetry is not None:
            print(f"  telemetry {summary_line(telemetry)}")
        for name, kv in inf.metadata.items():
            print(f"  metadata {name}: " + ", ".join(f"{k}={v}" for k, v in kv.items()))
        for a in inf.attachments:
            print(f"  attachment {a['name']} ({a.get('media_type', '?')}, {a.get('size_bytes', '?')} bytes)")
        return 0
    if cmd == "check":
        rep = logread.check(args.log)
        if args.json:
            print(json.dumps(rep.to_json(), indent=2))
        else:
            state = "ok" if rep.ok else ("complete with problems" if rep.complete else "DAMAGED")
            print(f"{rep.path}: {state}; {rep.readable_bytes} of {rep.size_bytes} bytes readable")
            print(f"  messages  {rep.message_count} readable, {rep.chunks_read} chunks ({rep.chunks_damaged} damaged)")
            print(f"  span      {_t(rep.first_log_time_ns)} .. last good {_t(rep.last_good_log_time_ns)}")
            _print_channels(rep.channels)
            for p in rep.problems:
                print(f"  problem: {p}")
            if not rep.complete:
                print(f"  fix: snorkel-hil log recover {rep.path}")
        return 0 if rep.ok else 1
    if cmd == "recover":
        out = args.output or args.log.with_suffix(".recovered.mcap")
        res = logread.recover(args.log, out)
        if args.json:
            print(
                json.dumps(
                    {"src": res.src.to_json(), "dst": res.dst, "messages_written": res.messages_written}, indent=2
                )
            )
        else:
            print(
                f"{res.dst}: {res.messages_written} messages on {len(res.src.channels)} channels recovered from "
                f"{args.log} (last good log time {_t(res.src.last_good_log_time_ns)})"
            )
        return 0
    if cmd == "merge":
        inf = logread.merge(args.a, args.b, args.output)
        if args.json:
            print(json.dumps(inf.to_json(), indent=2))
        else:
            print(f"{inf.path}: {inf.message_count} messages on {len(inf.channels)} channels")
        return 0
    if cmd == "export-can":
        fmt = args.format or args.out.suffix.lstrip(".").lower()
        if fmt not in logread.CAN_FORMATS:
            raise UsageError(f"{args.out}: cannot tell the format from the suffix; pass --format asc|blf|log")
        n = logread.export_can(args.log, fmt, args.out, topic=args.topic)
        print(f"{args.out}: {n} CAN frames ({fmt})")
        return 0
    if cmd == "metrics":
        import sys
        import warnings

        from hil.commands.common import metrics_table
        from hil.log_metrics import metrics_from_log

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = metrics_from_log(args.log, measured=args.measured)
        for w in caught:
            print(f"warning: {w.message}", file=sys.stderr)
        if args.json:
            print(json.dumps(result, indent=2))
        else:
            wall = result.get("wall_s")
            print(
                metrics_table(
                    {**result, "seed": result.get("seed", "-"), "wall_s": float("nan") if wall is None else wall}
                )
            )
        return 0
    raise LogError(f"unknown log action {cmd!r}")  # argparse prevents this
