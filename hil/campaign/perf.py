"""`perf --suite campaign`: 200 inproc runs of a 20 s scenario (configs/campaigns/scenarios/
square-yaw-20s.toml, pi, seeds 1..200) three ways in the same perf run:
    baseline   plain sequential calls in one process (Bench.load, run_inproc, result_json)
    1 worker   the whole campaign (run_campaign: futures, journal, parquet, junit, report) on an
               embedded cluster of 1 worker process
    2 workers  the same on 2 worker processes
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


def _campaign(n: int) -> Campaign:
    spec = CampaignFile(name="perf-campaign", scenarios=(str(SCENARIO),), controllers=("pi",),
                        seeds=tuple(range(1, n + 1)), plants=("tank",))
    cases = tuple(Case(str(SCENARIO), "pi", "tank", s, "inproc") for s in range(1, n + 1))
    return Campaign(spec, None, cases)


def _baseline(campaign: Campaign) -> float:
    from hil.runner import Bench, result_json, run_inproc

    def one(case: Case) -> dict:
        bench = Bench.load(case.scenario, None, case.plant, case.seed)
        record, info = run_inproc(bench)
        return result_json(bench, record, info)

    one(campaign.cases[0])   # imports and caches, as the workers' warm-up does
    t0 = time.perf_counter()
    for c in campaign.cases:
        one(c)
    return time.perf_counter() - t0


def _on_cluster(campaign: Campaign, workers: int) -> tuple[float, float]:
    from hil.campaign.cluster import open_cluster
    from hil.campaign.engine import run_campaign

    t0 = time.perf_counter()
    with open_cluster(None, workers) as c:
        start = time.perf_counter() - t0
        with tempfile.TemporaryDirectory(prefix="snorkel-perf-campaign-") as d:
            t1 = time.perf_counter()
            res = run_campaign(campaign, Path(d) / "out", cluster=c)
            wall = time.perf_counter() - t1
    if res.summary["failed"] or res.summary["done"] != len(campaign.cases):
        raise RuntimeError(f"perf campaign: {res.summary}")
    return start, wall


def run(n: int = N_RUNS) -> dict[str, float]:
    campaign = _campaign(n)
    base = _baseline(campaign)
    start1, t1 = _on_cluster(campaign, 1)
    start2, t2 = _on_cluster(campaign, 2)
    return {
        "campaign_runs": n,
        "campaign_baseline_s": base,
        "campaign_1_worker_s": t1,
        "campaign_2_workers_s": t2,
        "campaign_runs_per_s_baseline": n / base,
        "campaign_runs_per_s_1_worker": n / t1,
        "campaign_runs_per_s": n / t2,
        "campaign_overhead_fraction": t1 / base - 1.0,
        "campaign_speedup_2_workers": base / t2,
        "campaign_start_s": start2,
        "campaign_start_s_1_worker": start1,
    }
