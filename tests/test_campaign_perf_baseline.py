"""The campaign benchmarks' sequential baseline runs the same work as a campaign task: the case's
own controllers, not the scenario's defaults (hil/campaign/perf.py)."""

from __future__ import annotations

import pytest

from hil.campaign.case import run_case
from hil.campaign.perf import SCENARIO, _one
from hil.campaign.spec import Case


@pytest.mark.parametrize("controller", ["sm", "afsm"])
def test_perf_baseline_run_equals_the_campaign_task_run(controller: str) -> None:
    case = Case(str(SCENARIO), controller, "tank", 3, "inproc")
    task = run_case(case)
    assert task["error"] is None
    base = _one(case)
    for dof, metrics in base["dofs"].items():
        for name, value in metrics.items():
            assert task[f"{dof}.{name}"] == pytest.approx(value, rel=1e-12, abs=1e-15), f"{dof}.{name}"


def test_perf_baseline_differs_between_controllers() -> None:
    """The check above could not fail if the controller were ignored on both sides."""
    a = _one(Case(str(SCENARIO), "pi", "tank", 3, "inproc"))
    b = _one(Case(str(SCENARIO), "afsm", "tank", 3, "inproc"))
    assert a["dofs"]["yaw"]["position_error"] != b["dofs"]["yaw"]["position_error"]
