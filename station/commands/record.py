"""`snorkel-hil record --vehicle ID --connect EP --listen EP --out LOG`: the headless recorder.

A station program (the bench starts it as a process, as it starts world, vehicle, tether and the
TUI): a Zenoh session that connects to the vehicle's link (through the tether) and listens on a
bench-side endpoint where the world publishes its truth; it writes every telemetry kind to the MCAP
``--out`` (station/recorder_sub.py), the truth subscribed last, once the vehicle is present (the
world waits for that subscriber before it starts stepping).

It talks to the process that started it over stdin/stdout, one JSON object a line:

- stdin, first line: ``{"metadata": {record: {key: value}}, "attachments": [{"name", "path",
  "media_type"}]}`` (the run's metadata records, and files to attach, read from their paths);
- stdin, later lines: ``{"metadata": {...}}`` more metadata records (``run_end`` when the run
  ends); end of stdin ends the recording;
- stdout: ``recording LOG`` once the telemetry is subscribed, then ``truth`` once the truth is;
  at the end one line ``{"counts": {kind: messages}, "error": null | "..."}``.

Exit 0 when everything was recorded, 1 when the log could not be opened or a write failed (one
``error:`` line on stderr; the run it records goes on without it).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from drivers.cli_args import number


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vehicle", required=True, metavar="ID", help="vehicle id (snorkel/<id>/...)")
    p.add_argument("--connect", required=True, metavar="ENDPOINT", help="the vehicle's link (the tether's endpoint)")
    p.add_argument("--listen", default=None, metavar="ENDPOINT", help="bench-side endpoint the world's truth comes to")
    p.add_argument("--out", required=True, type=Path, metavar="LOG", help="MCAP file to write")
    p.add_argument(
        "--secrets",
        default=None,
        metavar="DIR",
        help="bench secrets folder: TLS + the station's password (the truth endpoint: world user only)",
    )
    p.add_argument(
        "--wait-vehicle-s",
        type=number(0.0, 3600.0),
        default=20.0,
        help="how long to wait for the vehicle before subscribing the truth anyway (s)",
    )


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _emit(text: str) -> None:
    print(text, flush=True)


def _read_json_line(line: str) -> dict[str, Any]:
    from drivers.errors import UsageError

    try:
        obj = json.loads(line)
    except json.JSONDecodeError as err:
        raise UsageError(f"stdin: expected one JSON object a line, but got {line[:80]!r} ({err})") from None
    if not isinstance(obj, dict):
        raise UsageError(f"stdin: expected a JSON object, but got {type(obj).__name__}")
    return obj


def run(args: argparse.Namespace) -> int:
    from drivers.errors import LogError
    from drivers.link.config import LinkConfig, open_session
    from drivers.link.presence import PresenceWatcher
    from station.recorder_sub import RECORDED, LinkRecorder

    if args.wait_vehicle_s < 0:
        from drivers.errors import UsageError

        raise UsageError(f"--wait-vehicle-s: expected a number >= 0, but got {args.wait_vehicle_s:g}")
    first = _read_json_line(sys.stdin.readline() or "{}")
    security = None
    if args.secrets is not None:
        from drivers.link.security import ensure_bench_secrets

        security = ensure_bench_secrets(args.secrets).recorder()
    session = open_session(
        LinkConfig(
            "station",
            args.vehicle,
            listen=(args.listen,) if args.listen else (),
            connect=(args.connect,),
            security=security,
        )
    )
    failed: list[str] = []

    def on_error(err: LogError) -> None:
        failed.append(str(err))
        _say(f"error: {err}; the run goes on without recording")

    recorder = None
    try:
        try:
            recorder = LinkRecorder(
                session,
                args.vehicle,
                str(args.out),
                first.get("metadata") or None,
                kinds=[k for k in RECORDED if k != "truth"],
                on_error=on_error,
            )
        except LogError as err:
            _say(f"error: {err}; the run goes on without a log")
            _emit(json.dumps({"counts": {}, "error": str(err)}))
            return 1
        for a in first.get("attachments", []):
            recorder.queue.add_attachment(a["name"], Path(a["path"]).read_bytes(), a["media_type"])
        _emit(f"recording {args.out}")
        # truth last: by the time the vehicle's presence is seen, the telemetry subscriptions reached it
        PresenceWatcher(session, args.vehicle, "vehicle").wait(True, args.wait_vehicle_s)
        recorder.add("truth")
        _emit("truth")
        for line in sys.stdin:
            if line.strip():
                for name, record in (_read_json_line(line).get("metadata") or {}).items():
                    recorder.queue.add_metadata(name, record)
    finally:
        if recorder is not None:
            recorder.close()
            err = recorder.queue.error
            _emit(json.dumps({"counts": dict(recorder.counts), "error": None if err is None else str(err)}))
        session.close()
    return 0 if recorder is not None and recorder.queue.error is None and not failed else 1
