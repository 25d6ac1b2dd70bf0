"""`perf --suite campaign`: 200 inproc runs of a 20 s scenario (configs/campaigns/scenarios/
square-yaw-20s.toml, pi, seeds 1..200) four ways in the same perf run:
    baseline   plain sequential calls in one plain process (Bench.load with the case's
               controllers, run_inproc, result_json), one of the two below, not the benchmark's
               own process (which hosts the clusters' schedulers and clients)
    1 worker   the whole campaign (run_campaign: futures, journal, parquet, junit, report) on an
               embedded cluster of 1 worker process
    2 workers  the same on 2 worker processes
    2 plain    the same runs split in two halves over two plain processes (concurrent.futures,
               started and warmed before the timing, no Dask): what these cores give two
               processes at that moment, the baseline of the 2-worker speedup
Each way runs the 200 as one campaign, once per pass, in PASSES passes whose orders form a Latin
square (each way takes each place once). Per pass p: overhead_p = t_1worker / t_baseline - 1,
speedup_p = t_baseline / t_2workers, ceiling_p = t_baseline / t_2plain. campaign_overhead_fraction
is the median of overhead_p (target <= 0.05), campaign_speedup_2_workers the median of speedup_p
(target >= 1.8 on 2 cores), beside campaign_speedup_2_workers_baseline, the median of ceiling_p;
`_min` and `_max` of each are its passes' extremes, the benchmark's own resolution on this VM at
that moment. Why medians of paired passes and not a sum: this VM's speed jumps between levels
(the same 40 runs in one plain process took 1.11, 1.33 or 1.5-1.6 s, from one block to the next,
2026-12-25), so one slow block in one way moved a summed figure by more than its target.
dask_empty_task_ms: Dask's own floor on the same 1-worker cluster, per task: 200 tasks that
return their argument, mapped in one batch and gathered (what a task pays whatever it computes);
dask_floor_fraction = that floor / the baseline's mean run: the overhead one task per run would
cost at least, which is why runs this short go several to a task (engine.TASK_TARGET_S).

campaign_start_s: the start-up of the first cluster this process opens (2 workers: scheduler,
workers, code check, imports), as a `campaign` or `paper` command pays it, the forkserver's
loading included (hil.campaign.cluster.start_forkserver); campaign_start_s_forked_1_worker, the
next cluster's, whose worker forks from the loaded server (what a second cluster in one process,
or a stuck worker's restart, costs). Neither is counted in the run times.

Issue 13's `paper` figure (also here): paper_wall_s, the wall `snorkel-hil paper --json` reports
for its 20 runs (hil.paper.cases: 5 experiments x 4 controllers, 160 s scenarios) through the
engine on its embedded cluster of 2 workers, in a fresh process, forkserver and cluster start-up
included; paper_wall_s_baseline, `paper --workers 0` (the 20 runs one after another in its own
process); paper_process_wall_s(_baseline), each whole process.

run_1000 (`perf --suite campaign-1000`, opt-in: ~5 min here): issue 13's 1000-run inproc campaign,
the paper's 20 runs x seeds 1..50 on tank with findings="paper" (`paper-seeds` at 50 seeds), the
whole campaign (run_campaign) on an embedded cluster of 2 workers, start-up included;
campaign_1000_wall_s_baseline_estimate: every 10th of its cases run one after another in a
plain process, times 10; campaign_1000_wall_s_2_plain_processes_estimate: the same cases split in two
halves over two plain processes (as the campaign suite's ceiling), times 10: what these two cores
gave at that moment, without Dask or the campaign's outputs."""

from __future__ import annotations

import json
import subprocess
import tempfile
import time
from pathlib import Path
from statistics import median

from hil.campaign.spec import CAMPAIGN_DIR, Campaign, CampaignFile, Case

N_RUNS = 200
PASSES = 4
WAYS = ("base", "one", "two", "pair")
SCENARIO = CAMPAIGN_DIR / "scenarios" / "square-yaw-20s.toml"


def _campaign(seeds: range) -> Campaign:
    spec = CampaignFile(
        name="perf-campaign", scenarios=(str(SCENARIO),), controllers=("pi",), seeds=tuple(seeds), plants=("tank",)
    )
    return Campaign(spec, None, tuple(Case(str(SCENARIO), "pi", "tank", s, "inproc") for s in seeds))


def _one(case: Case) -> dict:
    """The case's run as a plain call: its scenario, plant, seed and controllers (as a task runs it,
    hil/campaign/case.py), without the engine around it."""
    from hil.runner import Bench, result_json, run_inproc

    bench = Bench.load(case.scenario, None, case.plant, case.seed)
    bench.controllers = case.controllers(bench.scenario.test_dof)
    record, info = run_inproc(bench)
    return result_json(bench, record, info)


def _on_cluster(campaign: Campaign, cluster, out: Path) -> float:
    from hil.campaign.engine import run_campaign

    t0 = time.perf_counter()
    res = run_campaign(campaign, out, cluster=cluster)
    wall = time.perf_counter() - t0
    if res.summary["failed"] or res.summary["done"] != len(campaign.cases):
        raise RuntimeError(f"perf campaign: {res.summary}")
    return wall


def _plain(pool, campaign: Campaign, processes: int) -> float:
    """Wall seconds for the campaign's runs split over `processes` plain processes of `pool`, one
    after another in each. Not in this process: it hosts both clusters' schedulers and clients,
    whose event loops took the GIL from a baseline run here (1-22 % slower than in a plain
    process, measured)."""
    cases = list(campaign.cases)
    t0 = time.perf_counter()
    for part in [pool.submit(_sequential, cases[i::processes]) for i in range(processes)]:
        part.result()
    return time.perf_counter() - t0


def _sequential(cases: list[Case]) -> float:
    t0 = time.perf_counter()
    for c in cases:
        _one(c)
    return time.perf_counter() - t0


def _warm_process() -> None:
    _one(_campaign(range(1, 2)).cases[0])


def pass_orders(passes: int) -> list[tuple[str, ...]]:
    """The order of the ways in each pass: a cyclic Latin square (pass k starts at way k mod 4),
    so that over every 4 passes each way runs once in each place."""
    return [WAYS[k % len(WAYS) :] + WAYS[: k % len(WAYS)] for k in range(passes)]


def run(n: int = N_RUNS, passes: int = PASSES) -> dict[str, float]:
    """Each way runs the n runs as one campaign (as a user runs 200 cases) once per pass, in the
    orders of pass_orders; the figures are medians over the passes of each pass's ratio."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from hil.campaign.cluster import open_cluster

    _warm_process()  # imports and caches here too, as in the pool's processes and on the workers
    t: dict[str, list[float]] = {w: [] for w in WAYS}
    t0 = time.perf_counter()
    with open_cluster(None, 2) as two:  # this process's first: the forkserver's loading included
        start2 = time.perf_counter() - t0
        t0 = time.perf_counter()
        with (
            open_cluster(None, 1) as one,  # forked from the loaded forkserver
            tempfile.TemporaryDirectory(prefix="snorkel-perf-campaign-") as d,
            ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn"), initializer=_warm_process) as pool,
        ):
            start1 = time.perf_counter() - t0
            # the client's first campaign imports what writes its results (pyarrow, ~0.5 s), as
            # the baseline's first call imports the runner: once per process, before the timing
            warm = _campaign(range(n + 1, n + 3))
            _on_cluster(warm, one, Path(d) / "warm-one")
            _on_cluster(warm, two, Path(d) / "warm-two")
            _plain(pool, warm, 2)  # both plain processes started and warm
            campaign = _campaign(range(1, n + 1))
            ways = {
                "base": lambda k: _plain(pool, campaign, 1),
                "one": lambda k: _on_cluster(campaign, one, Path(d) / f"one-{k}"),
                "two": lambda k: _on_cluster(campaign, two, Path(d) / f"two-{k}"),
                "pair": lambda k: _plain(pool, campaign, 2),
            }
            for k, order in enumerate(pass_orders(passes)):
                for way in order:
                    t[way].append(ways[way](k))
            floor_s = _floor(one)
    runs = n * passes
    total = {w: sum(v) for w, v in t.items()}
    overhead = [o / b - 1.0 for o, b in zip(t["one"], t["base"])]
    speedup = [b / w for b, w in zip(t["base"], t["two"])]
    ceiling = [b / p for b, p in zip(t["base"], t["pair"])]
    return {
        "campaign_runs": runs,
        "campaign_passes": passes,
        "campaign_baseline_s": total["base"],
        "campaign_1_worker_s": total["one"],
        "campaign_2_workers_s": total["two"],
        "campaign_2_plain_processes_s": total["pair"],
        "campaign_runs_per_s_baseline": runs / total["base"],
        "campaign_runs_per_s_1_worker": runs / total["one"],
        "campaign_runs_per_s": runs / total["two"],
        "campaign_overhead_fraction": median(overhead),
        "campaign_overhead_fraction_min": min(overhead),
        "campaign_overhead_fraction_max": max(overhead),
        "campaign_speedup_2_workers": median(speedup),
        "campaign_speedup_2_workers_min": min(speedup),
        "campaign_speedup_2_workers_max": max(speedup),
        "campaign_speedup_2_workers_baseline": median(ceiling),
        "campaign_start_s": start2,
        "campaign_start_s_forked_1_worker": start1,
        "dask_empty_task_ms": 1e3 * floor_s,
        "dask_floor_fraction": floor_s / (total["base"] / runs),
        **paper_figures(),
    }


def _floor(cluster, n: int = 200) -> float:
    """Seconds per empty task on `cluster`: n tasks that return their argument, mapped in one
    batch and gathered, one item per task (what each task of a campaign pays whatever it runs)."""
    client = cluster.client
    t0 = time.perf_counter()
    futs = client.map(_identity, list(range(n)), pure=False)
    client.gather(futs)
    wall = time.perf_counter() - t0
    client.cancel(futs)
    return wall / n


def _identity(x):
    return x


def paper_figures() -> dict[str, float]:
    """`snorkel-hil paper --json` as a user runs it, each in a fresh process: on its embedded
    cluster of 2 workers (its forkserver's loading and the cluster's start included), and with
    --workers 0 (the 20 runs one after another in its own process, the baseline). paper_wall_s is
    the wall the command reports (from its start to its table), paper_process_wall_s the whole
    process (interpreter start and exit included)."""
    from hil.transport.bus_run import snorkel_command

    out: dict[str, float] = {}
    for key, extra in (("paper_wall_s_baseline", ["--workers", "0"]), ("paper_wall_s", [])):
        t0 = time.perf_counter()
        p = subprocess.run(snorkel_command() + ["paper", "--json", *extra], capture_output=True, text=True, timeout=300)
        process_s = time.perf_counter() - t0
        if p.returncode != 0:
            raise RuntimeError(f"perf campaign: `paper {' '.join(extra)}` exited {p.returncode}: {p.stderr[-500:]}")
        out[key] = float(json.loads(p.stdout)["wall_s"])
        out[key.replace("paper_wall_s", "paper_process_wall_s")] = process_s
    return out


def run_1000() -> dict[str, float]:
    from hil.campaign.engine import run_campaign
    from hil.campaign.spec import expand
    from hil.paper import CONTROLLERS, EXPERIMENTS

    spec = CampaignFile(
        name="perf-campaign-1000",
        scenarios=EXPERIMENTS,
        controllers=CONTROLLERS,
        seeds=tuple(range(1, 51)),
        plants=("tank",),
        findings="paper",
    )
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    campaign = expand(spec)
    assert len(campaign.cases) == 1000
    sample = Campaign(spec, None, campaign.cases[::10])
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn"), initializer=_warm_process) as pool:
        _plain(pool, _campaign(range(1, 3)), 2)  # both started and warm
        base = 10 * _plain(pool, sample, 1)
        pair = 10 * _plain(pool, sample, 2)
    with tempfile.TemporaryDirectory(prefix="snorkel-perf-campaign-1000-") as d:
        t0 = time.perf_counter()
        res = run_campaign(campaign, Path(d) / "out", workers=2)
        wall = time.perf_counter() - t0
    if res.summary["failed"] or res.summary["done"] != 1000:
        raise RuntimeError(f"perf campaign-1000: {res.summary}")
    return {
        "campaign_1000_runs": 1000,
        "campaign_1000_wall_s": wall,
        "campaign_1000_wall_s_baseline_estimate": base,
        "campaign_1000_wall_s_2_plain_processes_estimate": pair,
        "campaign_1000_speedup": base / wall,
    }
