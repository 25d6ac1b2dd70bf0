"""`snorkel-hil paper`: the paper's Section 5 (five scenarios x pi/sm/afsm/afsm-aw), table and verdicts."""
from __future__ import annotations

import argparse
import json
import time

from hil.commands.common import command_line_names, seed_arg


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=seed_arg, default=None, help="random seed, an integer >= 0")
    p.add_argument("--plant", default=None, metavar="FILE", help="truth profile for all five (default: tank)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--plots", default=None, metavar="DIR", help="write one PNG per experiment (Figs. 6-16 style)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: 2)")


def run(args: argparse.Namespace) -> int:
    from hil.paper import findings, run_all

    t0 = time.perf_counter()
    with command_line_names():  # --plant
        exps = run_all(args.plant, args.seed, args.workers)
    fnd = findings(exps)
    wall = time.perf_counter() - t0
    if args.plots:
        from hil.plots import write_paper_plots

        write_paper_plots(args.plots, args.plant, args.seed)
    if args.json:
        print(json.dumps({"experiments": exps, "findings": fnd, "wall_s": wall}, indent=2))
        return 0
    print(f"{'experiment':<20}{'dof':<6}{'controller':<10}{'pos_err':>10}{'vel_err':>10}{'effort_N':>10}{'sat_frac':>10}")
    for e in exps:
        for c, r in e["controllers"].items():
            dof = "heave" if "5.3" in e["id"] else "yaw"
            m = r["dofs"][dof]
            print(f"{e['id']:<20}{dof:<6}{c:<10}{m['position_error']:>10.4f}{m['velocity_error']:>10.4f}"
                  f"{m['effort']:>10.3f}{m['saturated_fraction']:>10.3f}")
    print()
    for f in fnd:
        tag = "REPORTED" if f.get("reported_only") else ("HOLDS" if f["holds"] else "DOES NOT HOLD")
        print(f"[{tag:>13}] {f['experiment']}: {f['claim']}")
    print(f"\n20 runs in {wall:.1f} s wall")
    return 0
