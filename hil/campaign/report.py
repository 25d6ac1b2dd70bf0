"""report.md with PNG plots, from a campaign's rows and verdicts (matplotlib Agg, no display):
    findings.png                each finding's decisive ratio over the groups, with its limit
    metric-<metric>.png         (sampled campaigns) the test DOF's metric against each sampled
                                deviation, one row per scenario, one colour per controller
and tables: the summary, the findings over groups, the ratios per group, the failed runs.
`group_table` is also what docs/robustness.md's tables are made of (hil.robustness)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hil.campaign.spec import Campaign
from hil.campaign.verdict import GroupFinding, _template_findings

SHORT_DEV = {
    "added_mass_scale": "M_a",
    "drag_scale": "drag",
    "thrust_coefficient_scale": "C_t",
    "advance_speed_loss": "adv",
    "tether_drag_N_per_m_s": "tether",
    "net_buoyancy_N": "buoy",
}
COLOURS = {"pi": "tab:blue", "sm": "tab:orange", "afsm": "tab:green", "afsm-aw": "tab:red"}
PLOT_METRICS = ("position_error", "velocity_error", "effort", "saturated_fraction")


def limits() -> dict[tuple[str, str], float]:
    return {(f["experiment"], f["claim"]): f["ratio_limit"] for f in _template_findings()}


def short_name(experiment: str, claim: str) -> str:
    """'5.1-square vel', '5.3-square pos', '5.2-square aw<pi', '5.2-square pi wins'."""
    exp = experiment.replace("paper-", "")
    if claim.startswith("pi has"):
        tag = "pi wins"
    elif claim.startswith("afsm-aw"):
        tag = "aw<pi"
    elif "velocity_error" in claim:
        tag = "vel"
    else:
        tag = "pos"
    return f"{exp} {tag}"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_findings(gf: list[GroupFinding], path: Path) -> Path | None:
    keys: list[tuple[str, str]] = []
    for f in gf:
        if (f.experiment, f.claim) not in keys:
            keys.append((f.experiment, f.claim))
    if not keys:
        return None
    lim = limits()
    plt = _plt()
    ncol = 3
    nrow = math.ceil(len(keys) / ncol)
    fig, axs = plt.subplots(nrow, ncol, figsize=(12, 2.8 * nrow), squeeze=False)
    for ax, key in zip(axs.flat, keys):
        r = np.array([f.ratio for f in gf if (f.experiment, f.claim) == key and math.isfinite(f.ratio)])
        if r.size:
            ax.hist(r, bins=min(30, max(5, r.size // 2)), color="0.5")
        ax.axvline(lim.get(key, 1.0), color="tab:red", ls="--", lw=1.2, label="limit")
        checked = next(f.checked for f in gf if (f.experiment, f.claim) == key)
        ax.set_title(f"{short_name(*key)}{'' if checked else ' (reported)'}", fontsize=9)
        ax.set_xlabel("decisive ratio", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axs.flat)[len(keys) :]:
        ax.axis("off")
    fig.suptitle("decisive ratio of each finding over the (plant, seed) groups; holds left of the red line")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def deviation_columns(rows: list[dict]) -> list[str]:
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k.startswith("dev.") and k not in cols]
    return cols


def plot_metric(campaign: Campaign, rows: list[dict], metric: str, path: Path) -> Path | None:
    from hil.config import load_scenario

    devs = deviation_columns(rows)
    if not devs:
        return None
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    test_dof = {c.scenario: c.scenario_ref for c in campaign.cases}
    plt = _plt()
    fig, axs = plt.subplots(
        len(scenarios), len(devs), figsize=(2.4 * len(devs), 2.0 * len(scenarios)), squeeze=False, sharex="col"
    )
    for i, sc in enumerate(scenarios):
        dof = load_scenario(test_dof.get(sc, sc)).test_dof
        for j, d in enumerate(devs):
            ax = axs[i][j]
            for ctl in dict.fromkeys(r["controller"] for r in rows):
                pts = [
                    (r[d], r.get(f"{dof}.{metric}"))
                    for r in rows
                    if r["scenario"] == sc and r["controller"] == ctl and not r.get("error")
                ]
                pts = [(x, y) for x, y in pts if x is not None and y is not None]
                if pts:
                    x, y = zip(*pts)
                    ax.scatter(x, y, s=6, color=COLOURS.get(ctl), label=ctl)
            if i == len(scenarios) - 1:
                ax.set_xlabel(d[len("dev.") :], fontsize=7)
            if j == 0:
                ax.set_ylabel(f"{sc.replace('paper-', '')}\n{dof}.{metric}", fontsize=7)
            ax.tick_params(labelsize=6)
    if axs[0][0].get_legend_handles_labels()[0]:
        axs[0][0].legend(fontsize=6)
    fig.suptitle(f"{metric} of the test DOF against each sampled deviation")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def _fmt(v) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.3f}"


def group_table(campaign: Campaign, rows: list[dict], gf: list[GroupFinding]) -> str:
    """Markdown: one line per (plant, seed) group, its sampled deviations, each finding's ratio
    (**bold** = the finding fails; the 5.2 "pi wins" lines are never bold: reported only) and
    whether all the others hold (whether the campaign checks them or only reports them)."""
    reported = {(f["experiment"], f["claim"]) for f in _template_findings() if f.get("reported_only")}
    keys: list[tuple[str, str]] = []
    for f in gf:
        if (f.experiment, f.claim) not in keys:
            keys.append((f.experiment, f.claim))
    groups = list(dict.fromkeys(f.group for f in gf))
    devs = deviation_columns(rows)
    dev_of = {}
    for r in rows:
        dev_of.setdefault(
            (r["plant"], "scenario" if r["seed"] is None else str(r["seed"])), {d: r.get(d) for d in devs}
        )
    head = (
        ["plant", "seed"]
        + [SHORT_DEV.get(d[len("dev.") :], d[len("dev.") :]) for d in devs]
        + [short_name(*k) for k in keys]
        + ["all"]
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for g in groups:
        fs = {(f.experiment, f.claim): f for f in gf if f.group == g}
        cells = [g[0], g[1]] + [f"{dev_of.get(g, {}).get(d, float('nan')):.2f}" for d in devs]
        for k in keys:
            f = fs[k]
            txt = _fmt(f.ratio)
            cells.append(f"**{txt}**" if k not in reported and not f.holds else txt)
        ok = all(f.holds for k, f in fs.items() if k not in reported)
        cells.append("holds" if ok else "FAIL")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def findings_table(findings: list[dict]) -> str:
    lines = [
        "| experiment | claim | checked | groups | holds in | ratio mean | ratio 5 % | ratio 95 % |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for f in findings:
        lines.append(
            f"| {f['experiment']} | {f['claim']} | {'yes' if f['checked'] else 'reported'} | {f['groups']} | "
            f"{100 * f['holds_fraction']:.0f} % | {_fmt(f['ratio_mean'])} | {_fmt(f['ratio_p05'])} | "
            f"{_fmt(f['ratio_p95'])} |"
        )
    return "\n".join(lines)


def write_report(
    campaign: Campaign, rows: list[dict], gf: list[GroupFinding], findings: list[dict], summary: dict, out: Path
) -> Path:
    out = Path(out)
    parts = [
        f"# Campaign {campaign.name}",
        "",
        campaign.spec.description,
        "",
        f"{summary['cases']} cases, {summary['done']} done ({summary['resumed']} from an earlier run), "
        f"{summary['failed']} failed; {summary['wall_s']:.1f} s wall on {summary['workers']} worker(s), "
        f"scheduler {summary['scheduler']}. Checks: {summary['checks']['passed']} passed, "
        f"{summary['checks']['failed']} failed. Rows: `results.parquet`; CI: `junit.xml`.",
        "",
    ]
    if summary.get("incomplete"):
        parts += [
            f"**INCOMPLETE**: the campaign was interrupted after {summary['done']} of {summary['cases']} runs; "
            "`snorkel-hil campaign FILE --out DIR --resume` completes it.",
            "",
        ]
    if findings:
        parts += ["## Findings over the (plant, seed) groups", "", findings_table(findings), ""]
        if plot_findings(gf, out / "findings.png"):
            parts += ["![decisive ratios](findings.png)", ""]
        parts += ["## Decisive ratio per group", "", group_table(campaign, rows, gf), ""]
    for m in PLOT_METRICS:
        if plot_metric(campaign, rows, m, out / f"metric-{m}.png"):
            parts += [f"![{m}](metric-{m}.png)", ""]
    bad = [r for r in rows if r.get("error")]
    if bad:
        parts += ["## Failed runs", "", "| case | error | worker |", "|---|---|---|"]
        parts += [f"| {r['case_id']} | {str(r['error']).replace('|', '/')} | {r.get('worker')} |" for r in bad]
        parts += ["", "The MCAP log of each failing case is in `failing/`.", ""]
    path = out / "report.md"
    path.write_text("\n".join(parts))
    return path
