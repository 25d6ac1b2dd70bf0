"""The campaign benchmarks' sequential baseline runs the same work as a campaign task: the case's
own controllers, not the scenario's defaults; and its passes put every way in every place of the
order alike (hil/campaign/perf.py)."""

from __future__ import annotations

import pytest

from hil.campaign.case import run_case
from hil.campaign.perf import SCENARIO, WAYS, _one, pass_orders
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


@pytest.mark.parametrize("passes", [4, 8])
def test_benchmark_passes_run_every_way_once_per_pass_and_in_every_place_alike(passes: int) -> None:
    orders = pass_orders(passes)
    assert len(orders) == passes
    assert all(sorted(o) == sorted(WAYS) for o in orders)  # each way once in each pass
    for place in range(len(WAYS)):  # each way first, second, ... equally often: drift falls on all alike
        counts = {w: sum(o[place] == w for o in orders) for w in WAYS}
        assert set(counts.values()) == {passes // len(WAYS)}, (place, counts)
