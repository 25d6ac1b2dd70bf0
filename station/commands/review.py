"""`snorkel-hil review LOG.mcap [--rrd OUT.rrd] [--no-spawn] [--rerun-analytics]`: a run log in Rerun
(station.review)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", type=Path, help="MCAP run log")
    p.add_argument(
        "--rrd",
        type=Path,
        default=None,
        help="write the recording to this .rrd (default without a viewer: LOG.rrd next to the log)",
    )
    p.add_argument(
        "--no-spawn",
        action="store_true",
        help="never start the viewer, even where there is a display ($DISPLAY / $WAYLAND_DISPLAY)",
    )
    p.add_argument(
        "--rerun-analytics",
        action="store_true",
        help="opt in: let the viewer send Rerun its usage analytics (default: off, station/viewer_privacy.py)",
    )


def run(args: argparse.Namespace) -> int:
    from station.review import review

    res = review(args.log, args.rrd, spawn=False if args.no_spawn else None, analytics=args.rerun_analytics)
    for note in res.notes:
        print(f"note: {note}", file=sys.stderr)
    where = []
    if res.spawned:
        where.append("viewer")
    if res.rrd:
        where.append(res.rrd)
    n = sum(res.counts.values())
    print(
        f"{res.log}: {n} messages -> {' and '.join(where)} in {res.seconds:.2f} s"
        + ("" if res.spawned else f" (open with: rerun {res.rrd})")
    )
    return 0
