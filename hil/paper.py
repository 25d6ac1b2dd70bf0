"""Section 5 reproduced: five experiments x four controllers, and the paper's findings checked."""

from __future__ import annotations

EXPERIMENTS = ("paper-5.1-square", "paper-5.1-triangle", "paper-5.2-square", "paper-5.2-triangle", "paper-5.3-square")
CONTROLLERS = ("pi", "sm", "afsm", "afsm-aw")


def cases(plant: str | None = None, seeds: list[int | None] | None = None, series_seed: object = False):
    """The 20 runs (x seeds) as campaign cases: each controller on its experiment's test DOF.
    The runs of seed `series_seed` (a seed of `seeds`, or None for the scenarios' own; False:
    none) also return the series of the figures (`paper --plots`), so that they plot the runs
    the table reports."""
    from hil.campaign.spec import Case

    out = []
    for seed in seeds or [None]:
        for e in EXPERIMENTS:
            for c in CONTROLLERS:
                out.append(
                    Case(e, c, plant or "tank", seed, "inproc", series=series_seed is not False and seed == series_seed)
                )
    return out


def experiments_from_rows(rows: list[dict]) -> list[dict]:
    """Campaign result rows of one (plant, seed) group -> [{id, controllers: {ctl: {"dofs": ...}}}]."""
    out = []
    for exp in EXPERIMENTS:
        ctrls = {}
        for r in rows:
            if r["scenario"] == exp and r["controller"] in CONTROLLERS and not r.get("error"):
                dofs: dict[str, dict] = {}
                for k, v in r.items():
                    dof, _, m = k.partition(".")
                    if dof in ("surge", "heave", "yaw") and m:
                        dofs.setdefault(dof, {})[m] = v
                ctrls[r["controller"]] = {
                    "scenario": exp,
                    "controller": r["controller"],
                    "transport": r["transport"],
                    "seed": r.get("run_seed"),
                    "plant": r["plant"],
                    "sim_s": r.get("sim_s"),
                    "wall_s": r.get("run_wall_s"),
                    "worker": r.get("worker"),
                    "dofs": dofs,
                }
        out.append({"id": exp, "controllers": ctrls})
    return out


def run_rows(case_list: list, scheduler: str | None = None, workers: int | None = None) -> list[dict]:
    """Result rows of the cases through the campaign engine (one Dask task per run); a failed run
    is an error here, since a paper table with a hole in it is no result."""
    from hil.campaign.engine import run_cases
    from hil.errors import SnorkelError

    rows = run_cases(case_list, scheduler=scheduler, workers=workers)
    bad = [f"{r['case_id']}: {r['error']}" for r in rows if r.get("error")]
    if bad:
        raise SnorkelError(f"{len(bad)} of {len(rows)} paper runs failed: " + "; ".join(bad[:3]))
    return rows


def run_all(
    plant: str | None = None, seed: int | None = None, workers: int | None = None, scheduler: str | None = None
) -> list[dict]:
    """The 20 runs through the campaign engine: experiments with results."""
    return experiments_from_rows(run_rows(cases(plant, [seed]), scheduler, workers))


def findings(experiments: list[dict]) -> list[dict]:
    """The findings as checked (issue 2), comparing afsm with pi and sm; afsm-aw with pi in 5.2.

    Each has `ratio`, the number that decides it, and `measure`, the metric it is taken on:
    afsm / min(pi, sm) (holds if <= 1.05 for the 5.1 velocity error, < 1 for position errors),
    afsm-aw / pi (< 1), and for the reported 5.2 winner pi / min(sm, afsm) (< 1 if pi wins, as the
    paper found). The 5.1 position findings are decided as the paper measured them (Section 5.1:
    the integral of the measured rate against the integral of the reference,
    `position_error_measured`); `truth_ratio` beside them is the same ratio against the true yaw
    angle, which also carries the gyro's residual-bias drift no controller can see (issue 15)."""
    by = {e["id"]: e["controllers"] for e in experiments}
    out = []

    def m(exp: str, ctl: str, dof: str, key: str) -> float:
        return by[exp][ctl]["dofs"][dof][key]

    def afsm_strictly_smaller(exp: str, dof: str, key: str, truth_key: str | None = None) -> dict:
        """afsm's `key` below both pi's and sm's; ratio afsm / min(pi, sm); with `truth_key`, the
        same ratio of that metric beside it (reported)."""
        p = {c: m(exp, c, dof, key) for c in ("pi", "sm", "afsm")}
        f = {
            "experiment": exp,
            "claim": f"afsm {dof}.{key.removesuffix('_measured')} strictly smaller than pi and sm",
            "measure": f"{dof}.{key}",
            "holds": p["afsm"] < p["pi"] and p["afsm"] < p["sm"],
            "ratio": p["afsm"] / min(p["pi"], p["sm"]),
            "ratio_limit": 1.0,
            "values": p,
        }
        if truth_key is not None:
            pt = {c: m(exp, c, dof, truth_key) for c in ("pi", "sm", "afsm")}
            f["truth_ratio"], f["truth_values"] = pt["afsm"] / min(pt["pi"], pt["sm"]), pt
        return f

    for exp in ("paper-5.1-square", "paper-5.1-triangle"):
        best = min(m(exp, "pi", "yaw", "velocity_error"), m(exp, "sm", "yaw", "velocity_error"))
        v = m(exp, "afsm", "yaw", "velocity_error")
        out.append(
            {
                "experiment": exp,
                "claim": "afsm yaw.velocity_error within 5 % of min(pi, sm)",
                "measure": "yaw.velocity_error",
                "holds": v <= 1.05 * best,
                "ratio": v / best,
                "ratio_limit": 1.05,
                "values": {"afsm": v, "best_of_pi_sm": best},
            }
        )
        out.append(afsm_strictly_smaller(exp, "yaw", "position_error_measured", truth_key="position_error"))
    out.append(afsm_strictly_smaller("paper-5.3-square", "heave", "position_error"))
    for exp in ("paper-5.2-square", "paper-5.2-triangle"):
        p = {c: m(exp, c, "yaw", "position_error") for c in CONTROLLERS}
        winner = min(("pi", "sm", "afsm"), key=lambda c: p[c])
        out.append(
            {
                "experiment": exp,
                "claim": "pi has the smallest yaw.position_error of pi/sm/afsm (as the paper found)",
                "measure": "yaw.position_error",
                "holds": winner == "pi",
                "reported_only": True,
                "winner": winner,
                "ratio": p["pi"] / min(p["sm"], p["afsm"]),
                "ratio_limit": 1.0,
                "values": p,
            }
        )
        out.append(
            {
                "experiment": exp,
                "claim": "afsm-aw yaw.position_error below pi's",
                "measure": "yaw.position_error",
                "holds": p["afsm-aw"] < p["pi"],
                "ratio": p["afsm-aw"] / p["pi"],
                "ratio_limit": 1.0,
                "values": {"afsm-aw": p["afsm-aw"], "pi": p["pi"]},
            }
        )
    return out


def seed_spread(rows: list[dict]) -> list[dict]:
    """Each finding over the seed groups of `rows` (one plant), in findings() order: the decisive
    ratio's min, median and max (and mean, 5-95 %), the truth ratio's where the finding has one,
    `holds_all` (a finding holds when it holds on every seed of the set), holds_fraction and the
    seeds on which it does not hold."""
    import numpy as np

    by_seed: dict = {}
    for r in rows:
        by_seed.setdefault(r["seed"], []).append(r)
    seeds = sorted(by_seed)
    per = [findings(experiments_from_rows(by_seed[s])) for s in seeds]
    out = []
    for i, f in enumerate(per[0]):
        r = np.array([p[i]["ratio"] for p in per])
        failing = [s for s, p in zip(seeds, per) if not p[i]["holds"]]
        row = {
            "experiment": f["experiment"],
            "claim": f["claim"],
            "measure": f["measure"],
            "groups": len(per),
            "reported_only": bool(f.get("reported_only")),
            "holds_all": not failing,
            "failing_seeds": failing,
            "holds_fraction": 1.0 - len(failing) / len(per),
            "ratio_limit": f["ratio_limit"],
            "ratio_min": float(r.min()),
            "ratio_median": float(np.median(r)),
            "ratio_max": float(r.max()),
            "ratio_mean": float(r.mean()),
            "ratio_p05": float(np.percentile(r, 5)),
            "ratio_p95": float(np.percentile(r, 95)),
        }
        if "truth_ratio" in f:
            tr = np.array([p[i]["truth_ratio"] for p in per])
            row.update(
                {
                    "truth_ratio_min": float(tr.min()),
                    "truth_ratio_median": float(np.median(tr)),
                    "truth_ratio_max": float(tr.max()),
                    "truth_failing_seeds": [s for s, p in zip(seeds, per) if not p[i]["truth_ratio"] < 1.0],
                }
            )
        out.append(row)
    return out
