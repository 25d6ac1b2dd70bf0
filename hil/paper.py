"""Section 5 reproduced: five experiments x four controllers, and the paper's findings checked."""
from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor

EXPERIMENTS = ("paper-5.1-square", "paper-5.1-triangle", "paper-5.2-square", "paper-5.2-triangle", "paper-5.3-square")
CONTROLLERS = ("pi", "sm", "afsm", "afsm-aw")


def _one(job: tuple[str, str, str | None, int | None]) -> tuple[str, str, dict]:
    from hil.runner import Bench, result_json, run_inproc

    exp, ctl, plant, seed = job
    bench = Bench.load(exp, None, plant, seed)
    bench.controllers[bench.scenario.test_dof] = ctl
    record, info = run_inproc(bench)
    res = result_json(bench, record, info)
    res["controller"] = ctl
    res["_series"] = None
    return exp, ctl, res


def run_all(plant: str | None = None, seed: int | None = None, workers: int | None = None) -> list[dict]:
    jobs = [(e, c, plant, seed) for e in EXPERIMENTS for c in CONTROLLERS]
    workers = workers or min(2, os.cpu_count() or 1)
    if workers > 1:
        with ProcessPoolExecutor(workers) as ex:
            results = list(ex.map(_one, jobs))
    else:
        results = [_one(j) for j in jobs]
    out = []
    for exp in EXPERIMENTS:
        ctrls = {}
        for e, c, r in results:
            if e == exp:
                r.pop("_series", None)
                ctrls[c] = r
        out.append({"id": exp, "controllers": ctrls})
    return out


def findings(experiments: list[dict]) -> list[dict]:
    """The findings as checked (issue 2), comparing afsm with pi and sm; afsm-aw with pi in 5.2."""
    by = {e["id"]: e["controllers"] for e in experiments}
    out = []

    def m(exp: str, ctl: str, dof: str, key: str) -> float:
        return by[exp][ctl]["dofs"][dof][key]

    for exp in ("paper-5.1-square", "paper-5.1-triangle"):
        best = min(m(exp, "pi", "yaw", "velocity_error"), m(exp, "sm", "yaw", "velocity_error"))
        v = m(exp, "afsm", "yaw", "velocity_error")
        out.append({"experiment": exp, "claim": "afsm yaw.velocity_error within 5 % of min(pi, sm)",
                    "holds": v <= 1.05 * best, "values": {"afsm": v, "best_of_pi_sm": best}})
        p = {c: m(exp, c, "yaw", "position_error") for c in ("pi", "sm", "afsm")}
        out.append({"experiment": exp, "claim": "afsm yaw.position_error strictly smaller than pi and sm",
                    "holds": p["afsm"] < p["pi"] and p["afsm"] < p["sm"], "values": p})
    exp = "paper-5.3-square"
    p = {c: m(exp, c, "heave", "position_error") for c in ("pi", "sm", "afsm")}
    out.append({"experiment": exp, "claim": "afsm heave.position_error strictly smaller than pi and sm",
                "holds": p["afsm"] < p["pi"] and p["afsm"] < p["sm"], "values": p})
    for exp in ("paper-5.2-square", "paper-5.2-triangle"):
        p = {c: m(exp, c, "yaw", "position_error") for c in CONTROLLERS}
        winner = min(("pi", "sm", "afsm"), key=lambda c: p[c])
        out.append({"experiment": exp, "claim": f"as found: smallest yaw.position_error of pi/sm/afsm is {winner}"
                    f" (the paper found pi)", "holds": winner == "pi", "reported_only": True, "values": p})
        out.append({"experiment": exp, "claim": "afsm-aw yaw.position_error below pi's",
                    "holds": p["afsm-aw"] < p["pi"], "values": {"afsm-aw": p["afsm-aw"], "pi": p["pi"]}})
    return out
