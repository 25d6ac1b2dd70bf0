"""Compiled vs plain: the paper's runs with the kernels compiled (this process) and as plain
Python (the same source under NUMBA_DISABLE_JIT=1, in a child process), metric by metric.

    python -m hil.kernel.oracle [--all]     # --all: the 20 runs of `paper`; default: AFSM on
                                            # each experiment's test DOF (what the test suite runs)

Prints the worst relative difference and exits 1 if any metric differs by more than 1e-12
relative (absolute floor 1e-15, for metrics that are zero).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

REL, ABS_FLOOR = 1e-12, 1e-15


def paper_metrics(controllers: tuple[str, ...] | None) -> dict[str, dict]:
    """{"experiment/controller": dofs metrics} of `paper`'s own cases (hil.paper.cases), each run
    here in this process by the campaign's run_case (no cluster: the kernels of this process).
    controllers None: AFSM on each experiment's test DOF only."""
    from hil.campaign.case import run_case
    from hil.paper import cases

    out: dict[str, dict] = {}
    for case in cases():
        if case.controller not in (controllers or ("afsm",)):
            continue
        row = run_case(case)
        if row.get("error"):
            raise RuntimeError(f"{case.case_id}: {row['error']}")
        dofs: dict[str, dict] = {}
        for k, v in row.items():
            dof, _, metric = k.partition(".")
            if dof in ("surge", "heave", "yaw") and metric:
                dofs.setdefault(dof, {})[metric] = v
        out[f"{case.scenario}/{case.controller}"] = dofs
    return out


def plain_metrics(controllers: tuple[str, ...] | None) -> dict[str, dict]:
    """paper_metrics in a child process with numba's JIT disabled (the kernels as plain Python)."""
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    arg = json.dumps(list(controllers) if controllers else None)
    p = subprocess.run(
        [sys.executable, "-m", "hil.kernel.oracle", "--child", arg],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    if p.returncode != 0:
        raise RuntimeError(f"plain-Python run failed ({p.returncode}): {p.stderr.strip()[-800:]}")
    return json.loads(p.stdout)


def differences(compiled: dict, plain: dict) -> list[tuple[str, float, float, float]]:
    """(run/dof/metric, compiled, plain, relative difference) of every metric, worst first."""
    rows = []
    if compiled.keys() != plain.keys():
        raise ValueError(f"different runs: {sorted(compiled)} vs {sorted(plain)}")
    for run, dofs in compiled.items():
        for dof, m in dofs.items():
            for key, a in m.items():
                b = plain[run][dof][key]
                diff = abs(a - b)
                rel = 0.0 if diff == 0.0 else diff / max(abs(b), ABS_FLOOR / REL)
                rows.append((f"{run}/{dof}/{key}", a, b, rel))
    return sorted(rows, key=lambda r: -r[3])


def agree(a: float, b: float) -> bool:
    return abs(a - b) <= max(REL * abs(b), ABS_FLOOR)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.kernel.oracle", description=__doc__.splitlines()[0])
    ap.add_argument("--all", action="store_true", help="all 20 runs of `paper` (default: AFSM only)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child is not None:
        ctl = json.loads(args.child)
        print(json.dumps(paper_metrics(tuple(ctl) if ctl else None)))
        return 0
    from hil.paper import CONTROLLERS

    controllers = CONTROLLERS if args.all else None
    rows = differences(paper_metrics(controllers), plain_metrics(controllers))
    bad = [r for r in rows if not agree(r[1], r[2])]
    print(f"{len(rows)} metrics, worst relative difference {rows[0][3]:.3g} ({rows[0][0]})")
    for name, a, b, rel in bad:
        print(f"DIFFERS {name}: compiled {a!r} plain {b!r} (relative {rel:.3g})")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
