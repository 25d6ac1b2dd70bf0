"""`snorkel-hil crash recorder|logs`: the crash and corruption campaigns of issue 14 (docs/reliability.md).

- ``crash recorder [--kills N] [--seed S] [--window-s W] [--targets recorder,vehicle] [--keep DIR] [--json]``:
  SIGKILL the processes that write a real-time bench run's log at random moments, then `log
  recover` + `log check` each and measure the loss (hil/recorder_kills.py).
- ``crash logs LOG [--random N] [--flips N] [--seed S] [--timeout-s T] [--json]``: every log reader
  on a real log cut and flipped many ways (hil/damaged_logs.py; also ``python -m hil.damaged_logs``).

Exit 0 only if everything held, 1 if something did not, 2 on a usage error.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hil.commands.common import integer, number, seed_arg


def _targets(text: str) -> tuple[str, ...]:
    from hil.recorder_kills import TARGETS

    names = tuple(t.strip() for t in text.split(",") if t.strip())
    bad = [t for t in names if t not in TARGETS]
    if not names or bad:
        raise argparse.ArgumentTypeError(f"expected a comma list of {', '.join(TARGETS)}, but got {text!r}")
    return names


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="crash_command", metavar="CAMPAIGN", required=True)

    p = sub.add_parser("recorder", help="SIGKILL the log writers of real runs; recover, check, measure the loss")
    p.add_argument("--kills", type=integer(1, 10_000), default=100, help="how many SIGKILLs (default 100)")
    p.add_argument("--seed", type=seed_arg, default=1, help="seed of the kill moments (and of the runs)")
    p.add_argument(
        "--window-s",
        type=number(0.0, 600.0),
        default=8.0,
        help="each kill at a random moment in [0, W] s after the world starts stepping (default 8)",
    )
    p.add_argument(
        "--targets",
        type=_targets,
        default=("recorder", "vehicle"),
        help="processes to kill, in turn: recorder (`snorkel-hil record`, the run's log), vehicle (its CAN tap)",
    )
    p.add_argument("--scenario", default="paper-5.1-square", help="a scenario longer than the window + 5 s")
    p.add_argument("--keep", type=Path, default=None, metavar="DIR", help="keep the damaged logs in DIR")
    p.add_argument("--json", action="store_true", help="print the report as JSON")

    p = sub.add_parser("logs", help="every log reader on a real log truncated and flipped many ways")
    p.add_argument("log", type=Path, help="an intact MCAP run log (e.g. from `snorkel-hil bench --headless`)")
    p.add_argument("--random", type=integer(0, 1_000_000), default=200, help="random truncation offsets")
    p.add_argument("--flips", type=integer(0, 1_000_000), default=200, help="copies with random bit flips in chunks")
    p.add_argument("--seed", type=seed_arg, default=1)
    p.add_argument(
        "--timeout-s", type=number(0.0, 1e6, lo_open=True), default=60.0, help="slower than this on one file: a hang"
    )
    p.add_argument("--json", action="store_true")


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    if args.crash_command == "logs":
        import os

        from hil import damaged_logs

        if not args.log.is_file():
            _say(f"error: {args.log}: no such file")
            return 1
        os.environ.setdefault("SNORKEL_NETNS", "1")  # readers open no bus: never re-exec
        rep = damaged_logs.campaign(args.log, args.random, args.flips, args.seed, args.timeout_s)
        damaged_logs.print_report(rep, args.json)
        return 0 if rep.ok else 1
    return _recorder(args)


def _recorder(args: argparse.Namespace) -> int:
    from drivers import netns
    from drivers.bus import resolve_kind
    from hil.commands.common import command_line_names
    from hil.recorder_kills import campaign

    if resolve_kind("auto") == "udp":
        netns.enter_private_netns_or_reexec(sys.argv[1:])

    def progress(k) -> None:
        loss = "-" if k.loss_s is None else f"{k.loss_s:.3f} s"
        _say(f"kill {k.index:3d} {k.target:<8} at {k.after_s:6.3f} s: loss {loss}, {k.messages} messages: {k.verdict}")

    with command_line_names():
        rep = campaign(args.kills, args.seed, args.window_s, args.targets, args.scenario, args.keep, progress)
    out = rep.to_json()
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        worst = out["worst_loss_s"]
        print(
            f"{out['kills']} kills ({out['per_target']}), {out['held']} held; worst loss "
            f"{'-' if worst is None else f'{worst:.3f} s'} (bound {out['max_loss_bound_s']:g} s); "
            f"load average {out['load_average_before']} -> {out['load_average_after']}; {out['wall_s']} s"
        )
        for f in out["failures"][:20]:
            print(f"  FAIL #{f['index']} {f['target']} at {f['after_s']} s: {f['verdict']}")
        for s in out["skipped"][:20]:
            print(f"  skipped {s}")
    return 0 if rep.ok else 1
