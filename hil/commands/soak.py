"""`snorkel-hil soak [--minutes N] [--seed S] [--json]`: the real-time bench for N minutes under a
seeded mix of controller switches, references and presets, node faults of every kind, tether
cuts around the failsafe with re-arms, 20 Hz commands and malformed CAN frames, checked
throughout (hil/soak.py says what each check holds).  Exit 0 only if every check holds, 1 if one
does not; `--json` prints the figures and each check's verdict.

The link is secured as the bench's (TLS, passwords, ACL; secrets from --secrets, default secrets/).
The run's log goes to --log (default logs/<UTC start>-soak.mcap).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
import time
from pathlib import Path

from drivers.cli_args import number
from hil.commands.common import seed_arg
from hil.soak import MIN_MINUTES


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--minutes",
        type=number(MIN_MINUTES, 1440.0),
        default=30.0,
        help=f"length of the soak in minutes ({MIN_MINUTES:g} .. 1440, default 30: the resources are judged after "
        "a warm-up of a third of it, at least 1 min)",
    )
    p.add_argument("--seed", type=seed_arg, default=1, help="seed of the schedule and the run, an integer >= 0")
    p.add_argument(
        "--warmup-s",
        type=number(0.0, 3600.0),
        default=None,
        help="resource figures are judged after this warm-up (s; default a third of the run, 60 .. 300)",
    )
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--log", default=None, metavar="PATH", help="MCAP path (default logs/<UTC>-soak.mcap)")
    p.add_argument(
        "--secrets",
        default=None,
        metavar="DIR",
        help="bench secrets folder (default secrets/ at the repo root, created on first run)",
    )


def _summary(rep: dict) -> str:
    lines = [
        f"soak {rep['minutes']:g} min, seed {rep['seed']}: {'PASS' if rep['ok'] else 'FAIL'}  "
        f"(wall {rep['wall_s']:.0f} s, load {', '.join(f'{x:.2f}' for x in rep['load_average'])})",
        f"log: {rep['log']}",
    ]
    for name, c in rep["checks"].items():
        detail = {k: v for k, v in c.items() if k not in ("ok", "processes", "by_purpose", "rearms", "problems")}
        lines.append(f"  {'ok  ' if c['ok'] else 'FAIL'} {name}: {json.dumps(detail)[:300]}")
        for p in c.get("problems", [])[:5]:
            lines.append(f"       {p}")
    for e in rep["errors"]:
        lines.append(f"  error: {e}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from drivers import netns
    from drivers.bus import resolve_kind
    from drivers.link.security import ensure_bench_secrets
    from hil.soak import Soak

    if resolve_kind("auto") == "udp":
        netns.enter_private_netns_or_reexec(sys.argv[1:])
    secrets = ensure_bench_secrets(Path(args.secrets).resolve() if args.secrets else None)
    log = (
        Path(args.log)
        if args.log
        else Path("logs") / (dt.datetime.now(dt.UTC).strftime("%Y%m%dT%H%M%SZ") + "-soak.mcap")
    )
    log.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    try:
        rep = Soak(args.minutes, args.seed, log=log, secrets=secrets, warmup_s=args.warmup_s).run()
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: everything it started is stopped; no verdict is no pass
        print(
            f"snorkel-hil soak: stopped after {time.monotonic() - t0:.0f} s of {args.minutes * 60:.0f}, "
            f"before its verdict: not a pass (the log so far: {log})",
            file=sys.stderr,
        )
        return 1
    print(json.dumps(rep, indent=2) if args.json else _summary(rep))
    return 0 if rep["ok"] else 1
