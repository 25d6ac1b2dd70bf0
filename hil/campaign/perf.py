"""`perf --suite campaign`: 200 inproc runs of a 20 s scenario (configs/campaigns/scenarios/
square-yaw-20s.toml, pi, seeds 1..200) three ways in the same perf run:
    baseline   plain sequential calls in one process (Bench.load, run_inproc, result_json)
    1 worker   the whole campaign (run_campaign: futures, journal, parquet, junit, report) on an
               embedded cluster of 1 worker process
    2 workers  the same on 2 worker processes
in 4 rounds of 50 runs, the three ways in turn.
campaign_overhead_fraction = t_1worker / t_baseline - 1 (target <= 0.05); campaign_speedup_2_workers
= t_baseline / t_2workers (target >= 1.8 on 2 cores); campaign_start_s: embedded cluster start-up
(scheduler, workers, code check, imports), not counted in the run times."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from hil.campaign.spec import CAMPAIGN_DIR, Campaign, CampaignFile, Case

N_RUNS = 200
SCENARIO = CAMPAIGN_DIR / "scenarios" / "square-yaw-20s.toml"


def _campaign(seeds: range) -> Campaign:
    spec = CampaignFile(
        name="perf-campaign", scenarios=(str(SCENARIO),), controllers=("pi",), seeds=tuple(seeds), plants=("tank",)
    )
    return Campaign(spec, None, tuple(Case(str(SCENARIO), "pi", "tank", s, "inproc") for s in seeds))


def _one(case: Case) -> dict:
    from hil.runner import Bench, result_json, run_inproc

    bench = Bench.load(case.scenario, None, case.plant, case.seed)
    record, info = run_inproc(bench)
    return result_json(bench, record, info)


def _baseline(campaign: Campaign) -> float:
    t0 = time.perf_counter()
    for c in campaign.cases:
        _one(c)
    return time.perf_counter() - t0


def _on_cluster(campaign: Campaign, cluster, out: Path) -> float:
    from hil.campaign.engine import run_campaign

    t0 = time.perf_counter()
    res = run_campaign(campaign, out, cluster=cluster)
    wall = time.perf_counter() - t0
    if res.summary["failed"] or res.summary["done"] != len(campaign.cases):
        raise RuntimeError(f"perf campaign: {res.summary}")
    return wall


def run(n: int = N_RUNS, rounds: int = 4) -> dict[str, float]:
    """The three ways take turns on n / rounds runs each, so a change of load from other
    processes during the benchmark falls on all three alike."""
    from hil.campaign.cluster import open_cluster

    _one(_campaign(range(1, 2)).cases[0])  # imports and caches, as the workers' warm-up does
    t = {"base": 0.0, "one": 0.0, "two": 0.0}
    t0 = time.perf_counter()
    with open_cluster(None, 1) as one:
        start1 = time.perf_counter() - t0
        t0 = time.perf_counter()
        with open_cluster(None, 2) as two, tempfile.TemporaryDirectory(prefix="snorkel-perf-campaign-") as d:
            start2 = time.perf_counter() - t0
            per = n // rounds
            for r in range(rounds):
                chunk = _campaign(range(1 + r * per, 1 + (r + 1) * per))
                t["base"] += _baseline(chunk)
                t["one"] += _on_cluster(chunk, one, Path(d) / f"one-{r}")
                t["two"] += _on_cluster(chunk, two, Path(d) / f"two-{r}")
    runs = per * rounds
    return {
        "campaign_runs": runs,
        "campaign_baseline_s": t["base"],
        "campaign_1_worker_s": t["one"],
        "campaign_2_workers_s": t["two"],
        "campaign_runs_per_s_baseline": runs / t["base"],
        "campaign_runs_per_s_1_worker": runs / t["one"],
        "campaign_runs_per_s": runs / t["two"],
        "campaign_overhead_fraction": t["one"] / t["base"] - 1.0,
        "campaign_speedup_2_workers": t["base"] / t["two"],
        "campaign_start_s": start2,
        "campaign_start_s_1_worker": start1,
    }
