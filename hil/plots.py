"""PNG figures of the paper's Section 5 experiments, in the manner of its Figs. 6-16.

One PNG per experiment, the four controllers overlaid on the test DOF:
    1. reference vs actual (the quantity the scenario commands: yaw rate in 5.1, yaw angle in
       5.2, depth in 5.3), true plant state
    2. tracking error (actual - reference) of that quantity
    3. thrust setpoint of the DOF's first thruster after limits (N), with the +-limit dashed
    4. f_hat and 5. g_hat of the adaptive controllers (afsm, afsm-aw) over time
The adaptation window is shaded. matplotlib's Agg backend: no display needed.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from hil.paper import CONTROLLERS, EXPERIMENTS
from hil.thrusters import DOF_THRUSTERS

COLOURS = {"pi": "tab:blue", "sm": "tab:orange", "afsm": "tab:green", "afsm-aw": "tab:red"}
ADAPTIVE = ("afsm", "afsm-aw")


def series_of(bench, record) -> dict:
    """The columns an experiment's figure needs, from the record of the run the table reports
    (hil.campaign.case returns them with the row when the case asks for `series`): time, the
    test DOF's reference and true state at each control instant, the thrust setpoint of its
    first thruster, f_hat and g_hat. At the control period (1 600 points for 160 s at 100 ms)
    there is nothing worth decimating."""
    t, cols, sp = record.arrays()
    dof = bench.scenario.test_dof
    kind = bench.scenario.reference_for(dof).kind
    key = "x" if kind == "position" else "v"
    return {
        "t": t,
        "dof": dof,
        "kind": kind,
        "ref": cols[f"{dof}.{key}_d"],
        "act": cols[f"{dof}.{key}"],
        "thrust": sp[:, DOF_THRUSTERS[dof][0]],
        "f_hat": cols[f"{dof}.f_hat"],
        "g_hat": cols[f"{dof}.g_hat"],
        "thrust_max": bench.thrusters.thrust_max_N,
        "window": bench.scenario.adaptation_window_s,
        "plant": bench.truth.name,
        "seed": bench.seed,
    }


def _labels(dof: str, kind: str) -> tuple[str, float]:
    """Axis label and display factor (rad -> deg for yaw)."""
    if dof == "yaw":
        return ("yaw angle (deg)" if kind == "position" else "yaw rate (deg/s)"), 180.0 / math.pi
    if dof == "heave":
        return ("depth (m)" if kind == "position" else "heave velocity (m/s)"), 1.0
    return ("surge distance (m)" if kind == "position" else "surge velocity (m/s)"), 1.0


def plot_experiment(exp: str, runs: dict[str, dict], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = next(iter(runs.values()))
    dof, kind = first["dof"], first["kind"]
    label, k = _labels(dof, kind)
    fig, ax = plt.subplots(5, 1, figsize=(10, 13), sharex=True)
    t = first["t"]
    ax[0].plot(t, k * first["ref"], "k--", lw=1.2, label="reference")
    for ctl, r in runs.items():
        c = COLOURS.get(ctl)
        err = r["act"] - r["ref"]
        if dof == "yaw" and kind == "position":
            err = (err + np.pi) % (2 * np.pi) - np.pi
        ax[0].plot(r["t"], k * r["act"], color=c, lw=1.0, label=ctl)
        ax[1].plot(r["t"], k * err, color=c, lw=1.0, label=ctl)
        ax[2].plot(r["t"], r["thrust"], color=c, lw=0.8, label=ctl)
        if ctl in ADAPTIVE:
            ax[3].plot(r["t"], r["f_hat"], color=c, lw=1.0, label=ctl)
            ax[4].plot(r["t"], r["g_hat"], color=c, lw=1.0, label=ctl)
    tm = first["thrust_max"]
    for y in (tm, -tm):
        ax[2].axhline(y, color="grey", ls=":", lw=1.0)
    unit = "rad/s^2" if dof == "yaw" else "m/s^2"
    ylabels = (label, f"error, {label}", "thrust setpoint (N)", f"f_hat ({unit})", "g_hat")
    for a, yl in zip(ax, ylabels):
        a.set_ylabel(yl)
        a.axvspan(0.0, first["window"], color="0.92", zorder=0)
        a.grid(True, lw=0.3)
        a.legend(loc="upper right", fontsize=8, ncol=5)
    ax[-1].set_xlabel("time (s)")
    fig.suptitle(f"{exp}: {dof} (plant {first['plant']}, seed {first['seed']}; shaded: adaptation window)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def write_paper_plots(out_dir: str | os.PathLike, rows: list[dict]) -> list[Path]:
    """<out_dir>/<experiment>.png for each of the five experiments, from the result rows of the
    runs `paper` tabulates (run with `series`, hil.paper.cases): the figures plot the same runs
    as the table, not a second set."""
    out = Path(out_dir)
    paths = []
    for exp in EXPERIMENTS:
        runs = {r["controller"]: r["series"] for r in rows if r["scenario"] == exp and r.get("series") is not None}
        missing = [c for c in CONTROLLERS if c not in runs]
        if missing:
            raise ValueError(f"paper --plots: no series of {exp} with {', '.join(missing)} in the runs")
        paths.append(plot_experiment(exp, {c: runs[c] for c in CONTROLLERS}, out / f"{exp}.png"))
    return paths
