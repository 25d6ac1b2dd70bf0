"""Closed loop: the paper's findings (as issue 2 checks them) hold across seeds; every
controller stays bounded on every scenario; runs are reproducible per seed.

Findings are never tuned to pass: if one fails here on a seed, that is a result to report.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.config import scenario_names
from hil.paper import CONTROLLERS, findings, run_all
from hil.runner import Bench, run_inproc, run_scenario

SEEDS = [None, 2, 3, 4, 5, 6]  # None: each scenario's own seed (the default run)
_cache: dict[int | None, list[dict]] = {}


def _findings(seed):
    if seed not in _cache:
        # workers=0: the engine's one-process path (bit-identical to a cluster's, test_campaign_engine);
        # a test worker is one core already, a cluster of its own would only oversubscribe the two
        _cache[seed] = findings(run_all(seed=seed, workers=0))
    return _cache[seed]


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS, ids=lambda s: f"seed={s if s is not None else 'default'}")
def test_paper_findings_hold(seed):
    checked = [f for f in _findings(seed) if not f.get("reported_only")]
    assert len(checked) == 7
    failed = [(f["experiment"], f["claim"], f["values"]) for f in checked if not f["holds"]]
    assert not failed, failed


@pytest.mark.slow
def test_reported_only_findings_are_reported_with_values():
    rep = [f for f in _findings(None) if f.get("reported_only")]
    assert {f["experiment"] for f in rep} == {"paper-5.2-square", "paper-5.2-triangle"}
    for f in rep:
        assert set(f["values"]) == set(CONTROLLERS)
        assert all(math.isfinite(v) and v >= 0.0 for v in f["values"].values())


def _bounded_job(job: tuple[str, str]) -> tuple[str, str, dict]:
    scenario, ctl = job
    bench = Bench.load(scenario, None, None, None)
    bench.controllers[bench.scenario.test_dof] = ctl
    record, info = run_inproc(bench)
    t, cols, sp = record.arrays()
    finite = bool(np.all(np.isfinite(sp)) and all(np.all(np.isfinite(v)) for v in cols.values()))
    metrics = record.metrics()
    return (
        scenario,
        ctl,
        {
            "finite": finite and all(math.isfinite(v) for m in metrics.values() for v in m.values()),
            "max_abs_setpoint": float(np.max(np.abs(sp))),
            "thrust_max": bench.thrusters.thrust_max_N,
            "steps": int(t.size),
            "n_steps": bench.n_steps,
        },
    )


@pytest.mark.slow
def test_every_controller_is_bounded_on_every_scenario():
    jobs = [(s, c) for s in scenario_names() for c in CONTROLLERS]
    results = [_bounded_job(j) for j in jobs]  # in this process (tests/conftest.py INPROCESS_FILES)
    bad = []
    for scenario, ctl, r in results:
        assert r["steps"] == r["n_steps"], (scenario, ctl)
        if not r["finite"] or r["max_abs_setpoint"] > r["thrust_max"] * (1 + 1e-12):
            bad.append((scenario, ctl, r))
    assert not bad, bad
    # and the limits are actually reached somewhere (5.2 saturates), so the bound is exercised
    assert max(r["max_abs_setpoint"] / r["thrust_max"] for _, _, r in results) == pytest.approx(1.0, rel=1e-9)


def test_same_seed_gives_identical_metrics_and_another_seed_different_ones():
    a = run_scenario("paper-5.3-square", "heave=afsm", seed=11)
    b = run_scenario("paper-5.3-square", "heave=afsm", seed=11)
    c = run_scenario("paper-5.3-square", "heave=afsm", seed=12)
    assert a["dofs"] == b["dofs"]
    assert a["dofs"]["heave"] != c["dofs"]["heave"]
    assert a["dofs"]["heave"]["position_error"] != c["dofs"]["heave"]["position_error"]
