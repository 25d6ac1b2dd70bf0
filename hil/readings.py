"""Issue 15's analyses, regenerated into docs/paper-readings.md and docs/robustness.md.

    python -m hil.readings [--seeds-dir DIR] [--remedy-dir DIR] [--workers N] [--figures DIR]

- the findings' spread over seeds: from the `paper-seeds` campaign's results.parquet
  (`snorkel-hil campaign paper-seeds --out DIR`), paper.seed_spread on its rows;
- the 5.1 measure (integrated gyro rate vs the truth) per controller, from the same rows;
- Section 5.3's remedy and the 5.2 saturation cases: from the `reference-remedy` campaign's
  results.parquet (configs/campaigns/reference-remedy.toml);
- the 5.3 buoyancy sweep: 5.3 on `tank` with net_buoyancy_N stepped, run through the campaign
  engine (hil.campaign.engine.run_cases) here;
- the 5.3 chattering: time series of seed 1's runs (in-process, the same Bench as the
  campaign's inproc case), the AFSM demand split into the terms of eq. 7.

Each table or figure replaces the text between `<!-- hil.readings:NAME -->` and
`<!-- /hil.readings:NAME -->` in its document; the prose around it is kept.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path

import numpy as np

from hil import paper

ROOT = Path(__file__).resolve().parents[1]
READINGS = ROOT / "docs" / "paper-readings.md"
ROBUSTNESS = ROOT / "docs" / "robustness.md"
FIGURES = ROOT / "docs" / "figures"
BUOYANCY_N = (-4.0, -2.0, 0.0, 1.0, 1.8, 3.0, 5.0)
REMEDY_PAIRS = (
    ("paper-5.3-square", "heave"),
    ("paper-5.2-square", "yaw"),
    ("paper-5.2-triangle", "yaw"),
    ("bench-5.2-triangle-fast", "yaw"),
)


def _f(x: float, nd: int = 3) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{nd}f}"


# ------------------------------------------------------------------ spread over seeds
def spread_table(rows: list[dict]) -> str:
    """Markdown: every finding's decisive ratio over the seed groups of rows (min/median/max)."""
    sp = paper.seed_spread([r for r in rows if r["seed"] is not None])
    out = [
        "| experiment | finding | measure | limit | min | median | max | holds on | verdict |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for s in sp:
        n_ok = s["groups"] - len(s["failing_seeds"])
        verdict = "reported" if s["reported_only"] else ("holds" if s["holds_all"] else "**does not hold**")
        fs = s["failing_seeds"]
        fail = f" (not: {', '.join(map(str, fs))})" if fs and len(fs) < s["groups"] else ""
        out.append(
            f"| {s['experiment']} | {s['claim']} | `{s['measure']}` | {s['ratio_limit']:g} | {_f(s['ratio_min'])} | "
            f"{_f(s['ratio_median'])} | {_f(s['ratio_max'])} | {n_ok} of {s['groups']}{fail} | {verdict} |"
        )
        if "truth_ratio_min" in s:
            tf = s["truth_failing_seeds"]
            out.append(
                f"| | same, against the true yaw angle (reported) | `yaw.position_error` | 1 | "
                f"{_f(s['truth_ratio_min'])} | {_f(s['truth_ratio_median'])} | {_f(s['truth_ratio_max'])} | "
                f"{s['groups'] - len(tf)} of {s['groups']}{' (not: ' + ', '.join(map(str, tf)) + ')' if tf else ''} | |"
            )
    return "\n".join(out)


def measure_table(rows: list[dict]) -> str:
    """Markdown: 5.1 yaw position error per controller, measured (the paper's) vs true, median
    [min, max] over the seeds of rows."""
    out = [
        "| experiment | controller | integrated gyro rate vs integrated reference (rad) "
        "| true yaw vs integrated reference (rad) |",
        "|---|---|---|---|",
    ]
    for exp in ("paper-5.1-square", "paper-5.1-triangle"):
        for c in paper.CONTROLLERS:
            rs = [r for r in rows if r["scenario"] == exp and r["controller"] == c and r["seed"] is not None]
            cell = []
            for k in ("yaw.position_error_measured", "yaw.position_error"):
                v = np.array([r[k] for r in rs])
                cell.append(f"{np.median(v):.4f} [{v.min():.4f}, {v.max():.4f}]")
            out.append(f"| {exp} | {c} | {cell[0]} | {cell[1]} |")
    return "\n".join(out)


def declared_table(out_dir: Path) -> str:
    """Markdown: each finding over the (profile, seed) groups of the declared-box campaign with
    seeds (robustness-declared-spread): min / median / max ratio and the groups where it fails."""
    from hil.campaign.journal import read_results
    from hil.campaign.spec import load_campaign
    from hil.campaign.verdict import group_findings

    campaign = load_campaign("robustness-declared-spread")
    gf = group_findings(campaign, read_results(out_dir))
    out = [
        "| experiment | finding | min | median | max | holds in | fails in (profile, seed) |",
        "|---|---|---|---|---|---|---|",
    ]
    order: list[tuple[str, str]] = []
    for f in gf:
        if (f.experiment, f.claim) not in order:
            order.append((f.experiment, f.claim))
    for exp, claim in order:
        fs = [f for f in gf if (f.experiment, f.claim) == (exp, claim)]
        r = np.array([f.ratio for f in fs])
        bad = [f"{f.group[0]}, {f.group[1]}" for f in fs if not f.holds]
        shown = (
            "all"
            if bad and len(bad) == len(fs)
            else "; ".join(bad[:6]) + (f"; ... ({len(bad)})" if len(bad) > 6 else "")
        )
        tag = " (reported)" if not fs[0].checked else ""
        out.append(
            f"| {exp} | {claim}{tag} | {np.nanmin(r):.3f} | {np.nanmedian(r):.3f} | {np.nanmax(r):.3f} | "
            f"{len(fs) - len(bad)} of {len(fs)} | {shown or '-'} |"
        )
    return "\n".join(out)


# ------------------------------------------------------------------ remedy and saturation
def _median(rows: list[dict], scenario: str, ctl: str, key: str) -> float:
    v = [r[key] for r in rows if r["scenario"] == scenario and r["controller"] == ctl and not r.get("error")]
    return float(np.median(v)) if v else math.nan


def remedy_table(rows: list[dict]) -> str:
    """Markdown: each experiment with Table 5's filter and with the saturated-velocity reference,
    four controllers, medians over the campaign's seeds."""
    out = [
        "| experiment | reference | controller | position error | saturated fraction | effort (N) | effort / pi's |",
        "|---|---|---|---|---|---|---|",
    ]
    for base, dof in REMEDY_PAIRS:
        for scen, label in ((base, "Table 5 filter"), (base + "-saturated", "saturated velocity")):
            pi_eff = _median(rows, scen, "pi", f"{dof}.effort")
            for c in paper.CONTROLLERS:
                eff = _median(rows, scen, c, f"{dof}.effort")
                out.append(
                    f"| {base} | {label} | {c} | {_f(_median(rows, scen, c, f'{dof}.position_error'), 4)} | "
                    f"{_f(_median(rows, scen, c, f'{dof}.saturated_fraction'))} | {_f(eff, 2)} | "
                    f"{_f(eff / pi_eff, 2)} |"
                )
    return "\n".join(out)


def _run_columns(scenario: str, dof: str, ctl: str, seed: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, x_d, true x) of the test DOF, one in-process run (the campaign's inproc case)."""
    from hil.runner import Bench, run_inproc

    b = Bench.load(scenario, None, None, seed)
    b.controllers[dof] = ctl
    rec, _ = run_inproc(b)
    t, c, _ = rec.arrays()
    return t, c[f"{dof}.x_d"], c[f"{dof}.x"]


def common_reference_table(seed: int = 1, window_s: float = 40.0) -> str:
    """Markdown: each law's position error against Table 5's x_d, with Table 5's reference and
    with the saturated-velocity one (which it then does not track): the same trajectory for both."""
    out = [
        "| experiment (seed 1) | controller | error vs Table 5 x_d, Table 5 reference | "
        "error vs Table 5 x_d, saturated-velocity reference | ratio |",
        "|---|---|---|---|---|",
    ]
    for base, dof in REMEDY_PAIRS:
        for c in paper.CONTROLLERS:
            t, x_d5, x_a = _run_columns(base, dof, c, seed)
            _, _, x_b = _run_columns(base + "-saturated", dof, c, seed)
            m = t >= window_s - 1e-9
            err = []
            for x in (x_a, x_b):
                e = x_d5[m] - x[m]
                if dof == "yaw":
                    e = (e + np.pi) % (2 * np.pi) - np.pi
                err.append(float(np.mean(np.abs(e))))
            out.append(f"| {base} | {c} | {err[0]:.4f} | {err[1]:.4f} | {err[1] / err[0]:.3f} |")
    return "\n".join(out)


def goal_lines(rows: list[dict]) -> str:
    """The 5.3 goal checked on every configuration of the remedy campaign: beats pi and sm on
    heave.position_error, saturated_fraction <= 0.10, effort <= 1.3 x pi's (per seed, all seeds)."""
    seeds = sorted({r["seed"] for r in rows if r["seed"] is not None})
    out = []
    for scen in ("paper-5.3-square", "paper-5.3-square-saturated"):
        for c in ("afsm", "afsm-aw"):
            ok_seeds = []
            for s in seeds:
                g = {r["controller"]: r for r in rows if r["scenario"] == scen and r["seed"] == s}
                best = min(g["pi"]["heave.position_error"], g["sm"]["heave.position_error"])
                m = g[c]
                if (
                    m["heave.position_error"] < best
                    and m["heave.saturated_fraction"] <= 0.10
                    and m["heave.effort"] <= 1.3 * g["pi"]["heave.effort"]
                ):
                    ok_seeds.append(s)
            out.append(f"- `{scen}` with `{c}`: meets all three on {len(ok_seeds)} of {len(seeds)} seeds")
    return "\n".join(out)


def aw_lines(rows: list[dict]) -> str:
    """afsm-aw against afsm: position-error ratio and saturated fractions, medians over seeds."""
    out = [
        "| experiment | reference | afsm-aw / afsm position error | saturated: afsm | saturated: afsm-aw | target |",
        "|---|---|---|---|---|---|",
    ]
    for base, dof in REMEDY_PAIRS[1:]:
        for scen, label in ((base, "Table 5 filter"), (base + "-saturated", "saturated velocity")):
            sat = _median(rows, scen, "afsm", f"{dof}.saturated_fraction")
            ratio = _median(rows, scen, "afsm-aw", f"{dof}.position_error") / _median(
                rows, scen, "afsm", f"{dof}.position_error"
            )
            target = "<= 0.80 and fewer saturated" if sat > 0 else "within 0.95-1.05"
            out.append(
                f"| {base} | {label} | {ratio:.3f} | {sat:.3f} | "
                f"{_median(rows, scen, 'afsm-aw', f'{dof}.saturated_fraction'):.3f} | {target} |"
            )
    return "\n".join(out)


def saturation_share(scenario: str, ctl: str = "afsm", seed: int = 1) -> tuple[float, float, float]:
    """(saturated fraction, share of the yaw position error accumulated while a horizontal
    thruster is at its limit, the same share counting also the Table 5 time constant after each
    saturated period) of one run after the adaptation window: how much error hedging can touch."""
    from hil.runner import Bench, run_inproc

    b = Bench.load(scenario, None, None, seed)
    b.controllers["yaw"] = ctl
    rec, _ = run_inproc(b)
    t, c, sp = rec.arrays()
    m = t >= b.scenario.adaptation_window_s - 1e-9
    e = np.abs((c["yaw.x_d"] - c["yaw.x"] + np.pi) % (2 * np.pi) - np.pi)[m]
    sat = (np.maximum(np.abs(sp[:, 0]), np.abs(sp[:, 1])) >= b.thrusters.thrust_max_N - 1e-6)[m]
    after = int(round(b.ctrl.reference_model["yaw_time_constant_s"] / b.ctrl.control_period_s))
    near = sat.copy()
    for k in np.flatnonzero(sat):
        near[k : k + after + 1] = True
    return float(sat.mean()), float(e[sat].sum() / e.sum()), float(e[near].sum() / e.sum())


def share_lines(scenarios: tuple[str, ...] = ("paper-5.2-square", "bench-5.2-triangle-fast")) -> str:
    out = [
        "| experiment (afsm, seed 1) | saturated fraction | share of position error while saturated | "
        "same, + T = 1.66 s after each saturated period |",
        "|---|---|---|---|",
    ]
    for scen in scenarios:
        f, s0, s1 = saturation_share(scen)
        out.append(f"| {scen} | {f:.3f} | {s0:.2f} | {s1:.2f} |")
    return "\n".join(out)


# ------------------------------------------------------------------ 5.3 buoyancy sweep
def buoyancy_rows(workers: int | None) -> list[dict]:
    """5.3 on tank with net_buoyancy_N in BUOYANCY_N (5.3's own -6 N on top), pi/sm/afsm, seed 1."""
    from hil.campaign.engine import run_cases
    from hil.campaign.spec import Case
    from hil.config import load_plant

    base = load_plant("tank").model_dump()
    cases = []
    for b in BUOYANCY_N:
        prof = dict(base, name=f"tank-buoyancy{b:+.1f}", net_buoyancy_N=b)
        for c in ("pi", "sm", "afsm"):
            cases.append(Case("paper-5.3-square", c, prof["name"], 1, "inproc", prof, (("net_buoyancy_N", b),)))
    return run_cases(cases, workers=workers)


def buoyancy_table(rows: list[dict], ki: float) -> str:
    out = [
        "| profile net_buoyancy_N | unmodelled (N) | pi | sm | afsm | afsm / min(pi, sm) | (6 - b) / K_i (m) |",
        "|---|---|---|---|---|---|---|",
    ]
    for b in BUOYANCY_N:
        e = {r["controller"]: r["heave.position_error"] for r in rows if r["dev.net_buoyancy_N"] == b}
        out.append(
            f"| {b:+.1f} | {b - 6.0:+.1f} | {e['pi']:.4f} | {e['sm']:.4f} | {e['afsm']:.4f} | "
            f"{e['afsm'] / min(e['pi'], e['sm']):.3f} | {(6.0 - b) / ki:.3f} |"
        )
    return "\n".join(out)


def buoyancy_figure(rows: list[dict], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for c, col in (("pi", "tab:blue"), ("sm", "tab:orange"), ("afsm", "tab:green")):
        y = [
            next(r["heave.position_error"] for r in rows if r["dev.net_buoyancy_N"] == b and r["controller"] == c)
            for b in BUOYANCY_N
        ]
        ax.plot(BUOYANCY_N, y, "o-", color=col, label=c)
    ax.set_xlabel("profile net_buoyancy_N (N, + up; 5.3 adds -6 N)")
    ax.set_ylabel("5.3 heave.position_error (m)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


# ------------------------------------------------------------------ 5.3 chattering
def chatter_series(
    scenario: str, ctl: str, noise_scale: float | None = None, seed: int = 1, r2: float | None = None
) -> dict:
    """One 5.3 run's heave columns and AFSM's eq. 7 terms (N, two thrusters together).
    noise_scale replaces the scenario's depth_noise_scale; r2 (a diagnostic outside Table 7)
    replaces the heave g adaptation rate."""
    from hil.runner import Bench, run_inproc

    b = Bench.load(scenario, None, None, seed)
    b.controllers["heave"] = ctl
    if noise_scale is not None:
        cond = b.scenario.conditions.model_copy(update={"depth_noise_scale": noise_scale})
        b.scenario = b.scenario.model_copy(update={"conditions": cond})
    if r2 is not None:
        ad = dict(b.ctrl.adaptation)
        ad["heave"] = ad["heave"].model_copy(update={"r2": r2})
        b.ctrl = b.ctrl.model_copy(update={"adaptation": ad})
    rec, _ = run_inproc(b)
    t, c, sp = rec.arrays()
    sg = b.ctrl.sliding["heave"]
    g = c["heave.g_hat"]
    v_d = c["heave.v_d"]
    a_d = np.diff(v_d, prepend=0.0) / b.ctrl.control_period_s  # the reference's backward difference
    de = c["heave.v_meas"] - v_d
    terms = {
        "-f_hat / g_hat": -c["heave.f_hat"] / g,
        "a_d / g_hat": a_d / g,
        "-lambda de / g_hat": -sg.lam * de / g,
        "-eta sat(B s) / g_hat": -sg.eta * np.clip(sg.B * c["heave.s"], -1.0, 1.0) / g,
    }
    return {
        "t": t,
        "x_d": c["heave.x_d"],
        "x": c["heave.x"],
        "x_meas": c["heave.x_meas"],
        "s": c["heave.s"],
        "g_hat": g,
        "f_hat": c["heave.f_hat"],
        "thrust": sp[:, 2],
        "v_err": c["heave.v_meas"] - c["heave.v"],
        "terms": terms,
        "window": b.scenario.adaptation_window_s,
        "thrust_max": b.thrusters.thrust_max_N,
        "eps": b.ctrl.adaptation["heave"].eps,
        "g_true": 1.0 / b.vehicle.nominal.heave_mass_kg,
        "B": sg.B,
        "metrics": rec.metrics()["heave"],
    }


def chatter_table(runs: dict[str, dict]) -> str:
    out = [
        "| run | heave velocity noise std (m/s) | s std | g_hat median | "
        + " | ".join(f"{k} std (N)" for k in next(iter(runs.values()))["terms"])
        + " | saturated fraction | position error (m) | effort (N) |",
        "|---" * 11 + "|",
    ]
    for name, r in runs.items():
        m = r["t"] >= r["window"] - 1e-9
        cells = " | ".join(f"{v[m].std():.1f}" for v in r["terms"].values())
        out.append(
            f"| {name} | {r['v_err'][m].std():.3f} | {r['s'][m].std():.3f} | {np.median(r['g_hat'][m]):.4f} | "
            f"{cells} | {r['metrics']['saturated_fraction']:.3f} | {r['metrics']['position_error']:.3f} | "
            f"{r['metrics']['effort']:.2f} |"
        )
    return "\n".join(out)


def chatter_figure(pi: dict, afsm: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(5, 1, figsize=(10, 12), sharex=True)
    t = afsm["t"]
    ax[0].plot(t, afsm["x_d"], "k--", lw=1.2, label="x_d")
    ax[0].plot(pi["t"], pi["x"], color="tab:blue", lw=1.0, label="pi (true depth)")
    ax[0].plot(t, afsm["x"], color="tab:green", lw=1.0, label="afsm (true depth)")
    ax[0].set_ylabel("depth (m)")
    ax[0].invert_yaxis()
    ax[1].plot(pi["t"], pi["thrust"], color="tab:blue", lw=0.6, label="pi")
    ax[1].plot(t, afsm["thrust"], color="tab:green", lw=0.6, label="afsm")
    for y in (afsm["thrust_max"], -afsm["thrust_max"]):
        ax[1].axhline(y, color="k", ls=":", lw=0.8)
    ax[1].set_ylabel("vfwd thrust (N)")
    ax[2].plot(t, afsm["g_hat"], color="tab:green", lw=1.0, label="afsm g_hat")
    ax[2].axhline(afsm["eps"], color="k", ls=":", lw=0.8, label="eps (projection floor, Table 7)")
    ax[2].axhline(afsm["g_true"], color="tab:gray", ls="--", lw=0.8, label="1 / m (Table 3)")
    ax[2].set_ylabel("g_hat (1/kg)")
    ax[3].plot(t, afsm["s"], color="tab:green", lw=0.6, label="afsm s")
    for y in (1.0 / afsm["B"], -1.0 / afsm["B"]):
        ax[3].axhline(y, color="k", ls=":", lw=0.8)
    ax[3].set_ylabel("s (m/s); boundary layer 1/B")
    for (k, v), col in zip(afsm["terms"].items(), ("tab:purple", "tab:red", "tab:brown", "tab:olive")):
        ax[4].plot(t, v, lw=0.6, color=col, label=k)
    ax[4].set_ylim(-120, 120)
    ax[4].set_ylabel("eq. 7 terms (N)")
    ax[4].set_xlabel("time (s)")
    for a in ax:
        a.axvspan(0, afsm["window"], color="0.92")
        a.legend(loc="upper right", fontsize=7)
        a.grid(alpha=0.3)
    fig.suptitle("Section 5.3, tank, seed 1: why afsm sits at its thrust limits")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


# ------------------------------------------------------------------ documents
def replace_block(text: str, name: str, body: str) -> str:
    """Replace the generated block `name` in text (it must exist: the prose places it)."""
    pat = re.compile(rf"(<!-- hil.readings:{re.escape(name)} -->\n).*?(<!-- /hil.readings:{re.escape(name)} -->)", re.S)
    if not pat.search(text):
        raise ValueError(f"no block '<!-- hil.readings:{name} -->' ... '<!-- /hil.readings:{name} -->' in the document")
    return pat.sub(lambda m: m.group(1) + body.rstrip("\n") + "\n" + m.group(2), text)


def main(argv: list[str] | None = None) -> int:
    from hil.campaign.journal import read_results
    from hil.config import load_controllers

    ap = argparse.ArgumentParser(prog="python -m hil.readings", description=__doc__.split("\n")[0])
    ap.add_argument("--seeds-dir", default="logs/campaigns/i15-paper-seeds", help="paper-seeds campaign folder")
    ap.add_argument(
        "--remedy-dir", default="logs/campaigns/i15-reference-remedy", help="reference-remedy campaign folder"
    )
    ap.add_argument(
        "--declared-dir",
        default="logs/campaigns/i15-robustness-declared-spread",
        help="robustness-declared-spread campaign folder ('': leave its block as it is)",
    )
    ap.add_argument("--workers", type=int, default=1, help="embedded Dask workers for the buoyancy sweep")
    ap.add_argument("--figures", default=str(FIGURES))
    a = ap.parse_args(argv)
    figs = Path(a.figures)
    figs.mkdir(parents=True, exist_ok=True)
    seeds = [r for r in read_results(Path(a.seeds_dir)) if not r.get("error")]
    remedy = [r for r in read_results(Path(a.remedy_dir)) if not r.get("error")]
    if not seeds or not remedy:
        raise SystemExit(f"no results in {a.seeds_dir if not seeds else a.remedy_dir}: run the campaign first")
    n = len({r["seed"] for r in seeds})
    rd = READINGS.read_text()
    rd = replace_block(rd, "measure-5.1", measure_table(seeds) + f"\n\nMedian [min, max] over seeds 1-{n}.")
    rd = replace_block(rd, "remedy", remedy_table(remedy))
    rd = replace_block(rd, "goal", goal_lines(remedy))
    rd = replace_block(rd, "remedy-common", common_reference_table())
    rd = replace_block(rd, "aw", aw_lines(remedy) + "\n\n" + share_lines())
    runs = {
        "afsm, 5.3 as specified (depth noise x2)": chatter_series("paper-5.3-square", "afsm"),
        "afsm, depth noise x1": chatter_series("paper-5.3-square", "afsm", 1.0),
        "afsm, no added depth noise (quantisation only)": chatter_series("paper-5.3-square", "afsm", 0.0),
        "afsm, saturated-velocity reference": chatter_series("paper-5.3-square-saturated", "afsm"),
        "sm, 5.3 as specified": chatter_series("paper-5.3-square", "sm"),
        "diagnostic, outside Table 7: afsm with r_2 = 0 (g_hat frozen)": chatter_series(
            "paper-5.3-square", "afsm", r2=0.0
        ),
    }
    rd = replace_block(rd, "chatter", chatter_table(runs))
    chatter_figure(
        chatter_series("paper-5.3-square", "pi"),
        runs["afsm, 5.3 as specified (depth noise x2)"],
        figs / "5.3-chattering.png",
    )
    brows = buoyancy_rows(a.workers)
    bad = [r["case_id"] for r in brows if r.get("error")]
    if bad:
        raise SystemExit(f"buoyancy sweep runs failed: {bad[:3]}")
    ki = load_controllers().pi["heave"].Ki
    rd = replace_block(rd, "buoyancy", buoyancy_table(brows, ki))
    buoyancy_figure(brows, figs / "5.3-buoyancy.png")
    READINGS.write_text(rd)
    rb = ROBUSTNESS.read_text()
    rb = replace_block(rb, "spread", spread_table(seeds) + f"\n\nSeeds 1-{n} on `tank` (campaign `paper-seeds`).")
    if a.declared_dir:
        rb = replace_block(rb, "declared-spread", declared_table(Path(a.declared_dir)))
    else:
        print("--declared-dir '': the declared-spread block of docs/robustness.md left as it was", file=sys.stderr)
    ROBUSTNESS.write_text(rb)
    print(f"wrote {READINGS}, {ROBUSTNESS}, {figs}/5.3-chattering.png, {figs}/5.3-buoyancy.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
