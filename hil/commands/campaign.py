"""`snorkel-hil campaign FILE`: many runs as one test plan on Dask distributed (docs/campaigns.md).

Exit 0 when every run completed and every check and every checked finding passed in every
group; 1 when the campaign ran and something failed; bad input exits 2 (one line, drivers/cli.py)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hil.commands.common import workers_arg


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE", help="campaign TOML: a name in configs/campaigns/ or a path")
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="an existing Dask scheduler: tcp://127.0.0.1:PORT, or tls://HOST:PORT with the bench CA "
        "(default: an embedded local cluster on 127.0.0.1)",
    )
    p.add_argument(
        "--workers",
        type=workers_arg,
        default=None,
        metavar="N",
        help="embedded cluster: worker processes (default: number of cores); 0 runs every case in this "
        "process; with --scheduler: wait for N workers",
    )
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default: logs/campaigns/<name>-<UTC>)")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue a killed or interrupted campaign in --out "
        "(default: its latest folder): runs already done are not run again",
    )
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")


def run(args: argparse.Namespace) -> int:
    from hil.campaign.engine import default_out, run_campaign
    from hil.campaign.spec import load_campaign
    from hil.commands.common import command_line_names
    from hil.errors import UsageError

    with command_line_names():  # the campaign FILE named on the command line: a bad one is exit 2
        campaign = load_campaign(args.file)
    if args.workers is not None and args.workers < 0:
        raise UsageError(f"--workers: expected >= 0, got {args.workers}")
    if args.workers == 0 and args.scheduler:
        raise UsageError("--workers 0 runs in this process: it takes no --scheduler")
    out = Path(args.out) if args.out else default_out(campaign.name, args.resume)
    if args.scheduler is None and args.workers != 0:  # the embedded cluster's: loads while we go on
        from hil.campaign.cluster import start_forkserver

        start_forkserver()
    progress = None if args.json else (lambda line: print(line, file=sys.stderr, flush=True))
    res = run_campaign(campaign, out, args.scheduler, args.workers, args.resume, progress=progress)
    if args.json:
        print(json.dumps(res.summary, indent=2))
    else:
        s = res.summary
        print(
            f"campaign {s['campaign']}: {s['done']}/{s['cases']} done ({s['resumed']} resumed), {s['failed']} failed, "
            f"checks {s['checks']['passed']} passed / {s['checks']['failed']} failed, {s['wall_s']:.1f} s on "
            f"{s['workers']} worker(s) ({s['scheduler']})"
        )
        for f in s["findings"]:
            print(
                f"  {f['experiment']}: {f['claim']}: holds in {100 * f['holds_fraction']:.0f} % of {f['groups']} "
                f"groups, ratio {f['ratio_mean']} [{f['ratio_p05']}, {f['ratio_p95']}]"
            )
        verdict = "PASS" if res.ok else "INCOMPLETE" if res.interrupted else "FAIL"
        print(f"{verdict}: {out}/report.md, junit.xml, results.parquet")
    if res.interrupted:  # the outputs cover the runs done; the exit code is Ctrl-C's / SIGTERM's (drivers.cli)
        print(f"campaign interrupted: `--resume --out {out}` completes it", file=sys.stderr)
        raise KeyboardInterrupt
    return 0 if res.ok else 1
