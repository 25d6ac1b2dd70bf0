"""`snorkel-hil replay LOG [--controller ...] [--set KEY=VALUE ...] [--scenario S] [--out FILE.mcap] [--json]`
and `snorkel-hil replay --check DIR` (docs/replay.md).

Exit codes: with the recorded software, 0 only when every recorded step was replayed and every
frame the vehicle sent is equal: "exact" on a run log that holds every input (lockstep), "matched"
on a CAN log (.asc/.blf/.log: no input record, so consistent but not proven exact); 1 on a
mismatch, a log it cannot use or a replay that is not exact; 2 on a usage error.  A what-if replay
(--controller/--set) exits 0 when it ran: its divergence is the answer, printed and in --json.
"""

from __future__ import annotations

import argparse
import json

from hil.errors import UsageError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "log",
        nargs="?",
        metavar="LOG",
        help="a run log (.mcap from `run --log` / `bench`) or a CAN log (.asc, .blf, candump .log)",
    )
    p.add_argument(
        "--check",
        default=None,
        metavar="DIR",
        help="replay every log in DIR (golden logs), one line each; exit 1 on any mismatch",
    )
    p.add_argument(
        "--controller", default=None, help="what-if: 'afsm' for all DOFs, or e.g. 'yaw=afsm,heave=pi' (others PI)"
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="what-if: a key of configs/controllers.toml, e.g. adaptation.yaw.r1=5.0 (repeatable)",
    )
    p.add_argument(
        "--scenario",
        default=None,
        metavar="S",
        help="references and controllers of a CAN log (it carries no metadata); a name or .toml",
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="FILE.mcap",
        help="write replayed and recorded setpoints and estimates to this MCAP (`review` shows it)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print {log, steps, frames_compared, mismatches, first_divergence, wall_s, realtime_factor}",
    )


def _summary(r) -> str:
    d = r.first_divergence
    head = (
        f"{r.log}: {r.steps}/{r.recorded_steps} steps, {r.frames_compared} frames compared, "
        f"{r.mismatches} mismatches, {r.wall_s:.2f} s ({r.realtime_factor:.0f}x real time)"
    )
    if d is not None:
        sig = f" {d.signal}" if d.signal else ""
        head += (
            f"\n  first divergence: step {d.step} (t = {d.t_s:g} s), {d.message} ({d.can_id:#x}){sig}: "
            f"recorded {d.recorded}, replayed {d.replayed}"
        )
    verdict = {
        "exact": "exact",
        "matched": "matched every frame (no input record: not proven exact)",
        "what-if": "what-if (open loop)",
    }.get(r.verdict, "NOT exact")
    return head + f"\n  {verdict}" + "".join(f"\n  note: {n}" for n in r.notes)


def run(args: argparse.Namespace) -> int:
    if args.check is not None:
        if args.log is not None:
            raise UsageError("give LOG or --check DIR, not both")
        from hil.replay.check import check_folder

        return check_folder(args.check, args.scenario)
    if args.log is None:
        raise UsageError("LOG is required (or --check DIR)")
    from hil.replay.engine import replay_one

    res = replay_one(args.log, args.scenario, args.controller, args.set, args.out)
    if args.json:
        print(json.dumps(res.to_json(), indent=2))
    else:
        print(_summary(res))
    if res.what_if:
        return 0
    return 0 if res.verdict in ("exact", "matched") else 1
