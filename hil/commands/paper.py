"""`snorkel-hil paper`: the paper's Section 5 (five scenarios x pi/sm/afsm/afsm-aw), table and verdicts.

The 20 runs (x `--seeds N`) go through the campaign engine (hil.campaign.engine, one Dask task
per run), as `campaign paper-seeds` does. With --seeds N each finding's decisive ratio over the
N seed groups (min, median, max) is printed beside the single-seed one, and the verdict is the
seeds' (a finding holds when it holds on every seed of the set). pos_err is against the true
state, pos_meas against the vehicle's own measured position (the paper's 5.1 measure)."""

from __future__ import annotations

import argparse
import json
import time

from hil.commands.common import command_line_names, seed_arg, workers_arg


def seeds_arg(text: str) -> int:
    """argparse type of ``--seeds``: a count of seeds, 1..10000."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer 1..10000, but got {text!r}") from None
    if not 1 <= value <= 10_000:
        raise argparse.ArgumentTypeError(f"expected an integer 1..10000, but got {text!r}")
    return value


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--seed",
        type=seed_arg,
        default=None,
        help="the single-seed run's seed, an integer >= 0 (default: each scenario's)",
    )
    p.add_argument(
        "--seeds",
        type=seeds_arg,
        default=None,
        metavar="N",
        help="also run seeds 1..N (1..10000) and report each finding's ratio over them",
    )
    p.add_argument("--plant", default=None, metavar="FILE", help="truth profile for all five (default: tank)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--plots", default=None, metavar="DIR", help="write one PNG per experiment (Figs. 6-16 style)")
    p.add_argument(
        "--workers",
        type=workers_arg,
        default=None,
        help="embedded Dask cluster processes (default: number of cores); 0: in this process",
    )
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="an existing Dask scheduler (as `campaign`)")


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    if args.scheduler is None and args.workers != 0:  # the embedded cluster's: loads while we do
        from hil.campaign.cluster import start_forkserver

        start_forkserver()
    from hil import paper

    single_seed = args.seed
    if single_seed is None:  # each scenario's own seed: one number if they share it (the paper's do: 1)
        from hil.config import load_scenario

        own = {load_scenario(e).seed for e in paper.EXPERIMENTS}
        single_seed = own.pop() if len(own) == 1 else None
    seeds: list[int | None] = [single_seed]
    if args.seeds:
        seeds += [s for s in range(1, args.seeds + 1) if s != single_seed]
    with command_line_names():  # --plant names a profile before any run starts
        from hil.config import load_plant

        load_plant(args.plant or "tank")
        cases = paper.cases(args.plant, seeds, series_seed=single_seed if args.plots else False)
    rows = paper.run_rows(cases, args.scheduler, args.workers)
    single = [r for r in rows if r["seed"] == single_seed]
    exps = paper.experiments_from_rows(single)
    fnd = paper.findings(exps)
    spread = (
        paper.seed_spread([r for r in rows if r["seed"] is not None and r["seed"] in range(1, (args.seeds or 0) + 1)])
        if args.seeds
        else None
    )
    wall = time.perf_counter() - t0
    if args.plots:  # the figures of the single-seed runs tabulated below, not a second set
        from hil.plots import write_paper_plots

        write_paper_plots(args.plots, single)
    if args.json:
        out = {"experiments": exps, "findings": fnd, "wall_s": wall}
        if spread is not None:
            out["seeds"] = {"n": args.seeds, "findings": spread}
        print(json.dumps(out, indent=2))
        return 0
    print(
        f"{'experiment':<20}{'dof':<6}{'controller':<10}{'pos_err':>10}{'pos_meas':>10}{'vel_err':>10}{'effort_N':>10}"
        f"{'sat_frac':>10}"
    )
    for e in exps:
        for c, r in e["controllers"].items():
            dof = "heave" if "5.3" in e["id"] else "yaw"
            m = r["dofs"][dof]
            print(
                f"{e['id']:<20}{dof:<6}{c:<10}{m['position_error']:>10.4f}{m['position_error_measured']:>10.4f}"
                f"{m['velocity_error']:>10.4f}"
                f"{m['effort']:>10.3f}{m['saturated_fraction']:>10.3f}"
            )
    print()
    for i, f in enumerate(fnd):
        print(finding_line(f, spread[i] if spread is not None else None))
    print(f"\n{len(rows)} runs in {wall:.1f} s wall")
    return 0


def finding_line(f: dict, spread: dict | None) -> str:
    """One finding: verdict, experiment, claim, measure, the single-seed ratio (and truth ratio
    where the finding has one) and, with a spread over seeds, its min / median / max."""
    if spread is None:
        ok = f["holds"]
    else:
        ok = spread["holds_all"]
    tag = "REPORTED" if f.get("reported_only") else ("HOLDS" if ok else "DOES NOT HOLD")
    found = f" (found: {f['winner']})" if "winner" in f else ""
    line = f"[{tag:>13}] {f['experiment']}: {f['claim']}{found}\n    measure {f['measure']}, ratio {f['ratio']:.3f}"
    if "truth_ratio" in f:
        line += f" (against the true state: {f['truth_ratio']:.3f})"
    if spread is not None:
        s = spread
        line += (
            f"\n    {s['groups']} seeds: min {s['ratio_min']:.3f}  median {s['ratio_median']:.3f}  "
            f"max {s['ratio_max']:.3f} (limit {s['ratio_limit']:g}); holds on {s['groups'] - len(s['failing_seeds'])}"
            f" of {s['groups']}"
        )
        if s["failing_seeds"] and len(s["failing_seeds"]) < s["groups"]:
            line += f", not on seeds {', '.join(map(str, s['failing_seeds']))}"
        if "truth_ratio_min" in s:
            line += (
                f"\n    against the true state: min {s['truth_ratio_min']:.3f}  median {s['truth_ratio_median']:.3f}"
                f"  max {s['truth_ratio_max']:.3f}"
            )
            if s["truth_failing_seeds"]:
                line += f", above 1 on seeds {', '.join(map(str, s['truth_failing_seeds']))}"
    return line
