"""Section 5 reproduced: five experiments x four controllers, and the paper's findings checked."""
from __future__ import annotations

EXPERIMENTS = ("paper-5.1-square", "paper-5.1-triangle", "paper-5.2-square", "paper-5.2-triangle", "paper-5.3-square")
CONTROLLERS = ("pi", "sm", "afsm", "afsm-aw")


def cases(plant: str | None = None, seeds: list[int | None] | None = None):
    """The 20 runs (x seeds) as campaign cases: each controller on its experiment's test DOF."""
    from hil.campaign.spec import Case

    out = []
    for seed in seeds or [None]:
        for e in EXPERIMENTS:
            for c in CONTROLLERS:
                out.append(Case(e, c, plant or "tank", seed, "inproc"))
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
                ctrls[r["controller"]] = {"scenario": exp, "controller": r["controller"], "transport": r["transport"],
                                          "seed": r.get("run_seed"), "plant": r["plant"], "sim_s": r.get("sim_s"),
                                          "wall_s": r.get("run_wall_s"), "worker": r.get("worker"), "dofs": dofs}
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


def run_all(plant: str | None = None, seed: int | None = None, workers: int | None = None,
            scheduler: str | None = None) -> list[dict]:
    """The 20 runs through the campaign engine: experiments with results."""
    return experiments_from_rows(run_rows(cases(plant, [seed]), scheduler, workers))


def findings(experiments: list[dict]) -> list[dict]:
    """The findings as checked (issue 2), comparing afsm with pi and sm; afsm-aw with pi in 5.2.

    Each has `ratio`, the number that decides it: afsm / min(pi, sm) (holds if <= 1.05 for the
    5.1 velocity error, < 1 for position errors), afsm-aw / pi (< 1), and for the reported 5.2
    winner pi / min(sm, afsm) (< 1 if pi wins, as the paper found)."""
    by = {e["id"]: e["controllers"] for e in experiments}
    out = []

    def m(exp: str, ctl: str, dof: str, key: str) -> float:
        return by[exp][ctl]["dofs"][dof][key]

    for exp in ("paper-5.1-square", "paper-5.1-triangle"):
        best = min(m(exp, "pi", "yaw", "velocity_error"), m(exp, "sm", "yaw", "velocity_error"))
        v = m(exp, "afsm", "yaw", "velocity_error")
        out.append({"experiment": exp, "claim": "afsm yaw.velocity_error within 5 % of min(pi, sm)",
                    "holds": v <= 1.05 * best, "ratio": v / best, "ratio_limit": 1.05, "values": {"afsm": v, "best_of_pi_sm": best}})
        p = {c: m(exp, c, "yaw", "position_error") for c in ("pi", "sm", "afsm")}
        out.append({"experiment": exp, "claim": "afsm yaw.position_error strictly smaller than pi and sm",
                    "holds": p["afsm"] < p["pi"] and p["afsm"] < p["sm"], "ratio": p["afsm"] / min(p["pi"], p["sm"]), "ratio_limit": 1.0,
                    "values": p})
    exp = "paper-5.3-square"
    p = {c: m(exp, c, "heave", "position_error") for c in ("pi", "sm", "afsm")}
    out.append({"experiment": exp, "claim": "afsm heave.position_error strictly smaller than pi and sm",
                "holds": p["afsm"] < p["pi"] and p["afsm"] < p["sm"], "ratio": p["afsm"] / min(p["pi"], p["sm"]), "ratio_limit": 1.0,
                "values": p})
    for exp in ("paper-5.2-square", "paper-5.2-triangle"):
        p = {c: m(exp, c, "yaw", "position_error") for c in CONTROLLERS}
        winner = min(("pi", "sm", "afsm"), key=lambda c: p[c])
        out.append({"experiment": exp, "claim": "pi has the smallest yaw.position_error of pi/sm/afsm (as the paper found)",
                    "holds": winner == "pi", "reported_only": True, "winner": winner,
                    "ratio": p["pi"] / min(p["sm"], p["afsm"]), "ratio_limit": 1.0, "values": p})
        out.append({"experiment": exp, "claim": "afsm-aw yaw.position_error below pi's",
                    "holds": p["afsm-aw"] < p["pi"], "ratio": p["afsm-aw"] / p["pi"], "ratio_limit": 1.0,
                    "values": {"afsm-aw": p["afsm-aw"], "pi": p["pi"]}})
    return out


def seed_spread(rows: list[dict]) -> list[dict]:
    """Each finding over the seed groups of `rows` (one plant), in findings() order: groups,
    holds_fraction and the decisive ratio's mean and 5-95 % range (hil.campaign.verdict)."""
    from hil.campaign.verdict import GroupFinding, summarize_findings

    by_seed: dict = {}
    for r in rows:
        by_seed.setdefault(r["seed"], []).append(r)
    gf = [GroupFinding((g[0]["plant"], str(seed)), f["experiment"], f["claim"], not f.get("reported_only"),
                       bool(f["holds"]), float(f["ratio"]), "")
          for seed, g in sorted(by_seed.items()) for f in findings(experiments_from_rows(g))]
    return summarize_findings(gf)
