"""Robustness of the paper findings over truth profiles the bench has never seen.

Samples truth profiles uniformly inside a range of deviations from the nominal model, runs the
five paper experiments x four controllers on each (hil.paper.run_all) and tabulates which
findings (hil.paper.findings) hold. The range over which the bench claims its findings
(DECLARED_RANGE) was decided with this module; docs/robustness.md has the measurements.

    python -m hil.robustness --range candidate --n 24 --seed 0 --json out.json

Nothing here changes a controller, a scenario or a stored profile: a profile is a temporary TOML
file handed to run_all as --plant would be.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import sys
import tempfile
import time
from pathlib import Path
from typing import Iterable

from hil.config import TruthProfile
from hil import paper

# (low, high) of each truth deviation, sampled uniformly and independently.
# added_mass_scale and drag_scale are one scale for all DOFs (surge, sway, heave, yaw) per sample.
KEYS = ("added_mass_scale", "drag_scale", "thrust_coefficient_scale", "advance_speed_loss",
        "tether_drag_N_per_m_s", "net_buoyancy_N")

# What was tried first (issue 2's example range plus thruster and tether deviations).
CANDIDATE_RANGE: dict[str, tuple[float, float]] = {
    "added_mass_scale": (0.8, 1.5),
    "drag_scale": (0.7, 2.0),
    "thrust_coefficient_scale": (0.7, 1.1),
    "advance_speed_loss": (0.0, 0.5),
    "tether_drag_N_per_m_s": (0.0, 5.0),
    "net_buoyancy_N": (-10.0, 10.0),
}

# The range over which the findings are claimed (docs/paper-readings.md, docs/robustness.md):
# the candidate range narrowed to where the measurements found the findings to hold. The
# binding finding is 5.1-triangle's "afsm yaw.position_error strictly below pi and sm": it fails
# where the truth's yaw is close to the nominal model (added mass <= 1.0x, drag <= 1.3x, C_t >= 0.9x),
# so SM's model is nearly right; 5.3's fails when the unmodelled buoyancy (profile - 6 N) gets
# small (profile >= +1.8 N). The worst corner (1.2, 1.5, 0.85, 0, 0, +1) was measured to hold.
DECLARED_RANGE: dict[str, tuple[float, float]] = {
    "added_mass_scale": (1.2, 1.5),
    "drag_scale": (1.5, 2.0),
    "thrust_coefficient_scale": (0.7, 0.85),
    "advance_speed_loss": (0.0, 0.5),
    "tether_drag_N_per_m_s": (0.0, 5.0),
    "net_buoyancy_N": (-10.0, 1.0),
}

RANGES = {"candidate": CANDIDATE_RANGE, "declared": DECLARED_RANGE}


def sample_profiles(rng_range: dict[str, tuple[float, float]], n: int, seed: int) -> list[TruthProfile]:
    """n profiles drawn uniformly inside rng_range (seeded: the same seed gives the same profiles)."""
    rng = random.Random(seed)
    out = []
    for i in range(n):
        vals = {k: round(rng.uniform(*rng_range[k]), 4) for k in KEYS}
        out.append(TruthProfile(name=f"robust-s{seed}-{i}", description="random profile (hil.robustness)",
                                skew_symmetric_coriolis=True, **vals))
    return out


def profile_values(p: TruthProfile) -> dict[str, float]:
    return {"added_mass_scale": p.added_mass_scale.surge, "drag_scale": p.drag_scale.surge,
            "thrust_coefficient_scale": p.thrust_coefficient_scale, "advance_speed_loss": p.advance_speed_loss,
            "tether_drag_N_per_m_s": p.tether_drag_N_per_m_s, "net_buoyancy_N": p.net_buoyancy_N}


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def write_profile(p: TruthProfile, directory: str | Path) -> Path:
    """Write p as a plant TOML file that hil.config.load_plant reads back to an equal profile."""
    path = Path(directory) / f"{p.name}.toml"
    data = p.model_dump()
    path.write_text("".join(f"{k} = {_toml_value(v)}\n" for k, v in data.items()))
    return path


def evaluate(p: TruthProfile, seed: int | None = None, workers: int | None = None) -> dict:
    """Run the five experiments x four controllers on profile p; return its values and findings."""
    with tempfile.TemporaryDirectory(prefix="snorkel-robust-") as d:
        path = write_profile(p, d)
        t0 = time.monotonic()
        exps = paper.run_all(plant=str(path), seed=seed, workers=workers)
        wall = time.monotonic() - t0
    fs = paper.findings(exps)
    return {"profile": p.name, "values": profile_values(p), "seed": seed, "wall_s": wall,
            "findings": fs, "all_hold": all(f["holds"] for f in fs if not f.get("reported_only"))}


def short_claim(f: dict) -> str:
    exp = f["experiment"].replace("paper-", "")
    c = f["claim"]
    if f.get("reported_only"):
        tag = "winner"
    elif c.startswith("afsm-aw"):
        tag = "aw<pi"
    elif "velocity_error" in c:
        tag = "vel"
    else:
        tag = "pos"
    return f"{exp}:{tag}"


def table(results: Iterable[dict]) -> str:
    results = list(results)
    if not results:
        return "(no results)"
    cols = [short_claim(f) for f in results[0]["findings"]]
    head = ["#", "M_a", "drag", "C_t", "adv", "teth", "buoy"] + cols + ["all"]
    rows = []
    for i, r in enumerate(results):
        v = r["values"]
        row = [str(i), f"{v['added_mass_scale']:.2f}", f"{v['drag_scale']:.2f}",
               f"{v['thrust_coefficient_scale']:.2f}", f"{v['advance_speed_loss']:.2f}",
               f"{v['tether_drag_N_per_m_s']:.1f}", f"{v['net_buoyancy_N']:+.1f}"]
        for f in r["findings"]:
            if f.get("reported_only"):
                row.append(min(("pi", "sm", "afsm"), key=lambda c: f["values"][c]))
            else:
                row.append("ok" if f["holds"] else "FAIL")
        row.append("ok" if r["all_hold"] else "FAIL")
        rows.append(row)
    w = [max(len(h), *(len(r[j]) for r in rows)) for j, h in enumerate(head)]
    lines = ["  ".join(h.rjust(w[j]) for j, h in enumerate(head))]
    lines += ["  ".join(c.rjust(w[j]) for j, c in enumerate(r)) for r in rows]
    held = {c: sum(1 for r in results if r["findings"][j]["holds"]) for j, c in enumerate(cols)}
    lines.append("holds in: " + ", ".join(f"{c} {n}/{len(results)}" for c, n in held.items()))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.robustness", description=__doc__.split("\n")[0])
    ap.add_argument("--range", choices=sorted(RANGES), default="candidate")
    ap.add_argument("--n", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0, help="seed of the profile sampler")
    ap.add_argument("--run-seed", type=int, default=None, help="bench seed (noise, biases); default: scenario's")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=LO:HI",
                    help="override one key's range, e.g. net_buoyancy_N=-5:5")
    ap.add_argument("--json", metavar="FILE")
    a = ap.parse_args(argv)
    rr = dict(RANGES[a.range])
    for s in a.set:
        k, lohi = s.split("=")
        lo, hi = (float(x) for x in lohi.split(":"))
        if k not in rr:
            ap.error(f"unknown key {k}")
        rr[k] = (lo, hi)
    results = []
    for p in sample_profiles(rr, a.n, a.seed):
        r = evaluate(p, a.run_seed, a.workers)
        results.append(r)
        bad = [short_claim(f) for f in r["findings"] if not f["holds"] and not f.get("reported_only")]
        print(f"{p.name}: {r['values']} {r['wall_s']:.1f}s {'ok' if not bad else 'FAIL ' + ' '.join(bad)}",
              file=sys.stderr, flush=True)
        if a.json:
            Path(a.json).write_text(json.dumps({"range": rr, "seed": a.seed, "results": results}, indent=1))
    print(table(results))
    return 0 if all(r["all_hold"] for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
