"""The one way the bench runs many runs: one Dask future per case (hil.campaign.case.run_case),
rows journalled as they finish, then verdicts, summary.json, junit.xml, report.md and the MCAP
of every failing case. `workers=0` runs the same function in this process, one case after
another (for debugging and as the benchmark's baseline)."""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from hil.campaign import journal as J
from hil.campaign.case import run_case, run_case_logged
from hil.campaign.spec import Campaign, Case
from hil.campaign.verdict import case_checks, group_findings, summarize_findings
from hil.errors import SnorkelError

LOGS = Path("logs") / "campaigns"
MAX_FAILING_LOGS = 50


class CampaignError(SnorkelError):
    """The campaign's output folder or resume state is not usable."""


def _error_row(case: Case, err: BaseException, wall_s: float) -> dict:
    return {
        "case_id": case.case_id,
        "scenario": case.scenario,
        "controller": case.controller,
        "plant": case.plant,
        "seed": case.seed,
        "transport": case.transport,
        **{f"dev.{k}": v for k, v in case.deviations},
        "error": f"{type(err).__name__}: {err}",
        "wall_s": wall_s,
        "worker": "(lost)",
    }


def _map(cluster, fn: Callable, items: list, on_done: Callable[[int, object], None], *args) -> None:
    """fn(item, *args) for every item, one task each, on_done(index, result) as each finishes."""
    if cluster is None:
        for i, it in enumerate(items):
            on_done(i, fn(it, *args))
        return
    from distributed import as_completed

    client = cluster.client
    futs = {
        client.submit(fn, it, *args, pure=False, key=f"{getattr(fn, '__name__', 'task')}-{i}-{time.time_ns()}"): i
        for i, it in enumerate(items)
    }
    for fut in as_completed(list(futs)):
        i = futs[fut]
        try:
            res = fut.result()
        except Exception as err:  # noqa: BLE001 -- worker lost, unpicklable...: the case failed
            res = err
        finally:
            fut.release()
        on_done(i, res)


def map_tasks(
    fn: Callable, items: list, *args, scheduler: str | None = None, workers: int | None = None, cluster=None
) -> list:
    """Results of fn(item, *args) in item order, one task per item on the cluster (for `paper
    --plots`, whose tasks return series rather than rows). A task that raised re-raises here."""
    out: list = [None] * len(items)

    def done(i, res):
        out[i] = res

    _with_cluster(lambda c: _map(c, fn, items, done, *args), scheduler, workers, cluster)
    for r in out:
        if isinstance(r, BaseException):
            raise r
    return out


def _with_cluster(body: Callable, scheduler, workers, cluster):
    if cluster is not None or workers == 0:
        return body(cluster)
    from hil.campaign.cluster import open_cluster

    with open_cluster(scheduler, workers) as c:
        return body(c)


def run_cases(
    cases: list[Case],
    timeout_s: float = 900.0,
    scheduler: str | None = None,
    workers: int | None = None,
    cluster=None,
    on_row: Callable[[dict], None] | None = None,
) -> list[dict]:
    """Rows of every case in case order (a raising or lost case gives a row with its error)."""
    rows: list[dict | None] = [None] * len(cases)
    t0 = {"t": time.perf_counter()}

    def done(i, res):
        row = res if isinstance(res, dict) else _error_row(cases[i], res, time.perf_counter() - t0["t"])
        rows[i] = row
        if on_row is not None:
            on_row(row)

    _with_cluster(
        lambda c: _map(c, run_case, list(cases), done, timeout_s, None, c.code if c else None),
        scheduler,
        workers,
        cluster,
    )
    return [r for r in rows if r is not None]


# ---------------------------------------------------------------- a campaign into a folder
def default_out(name: str, resume: bool) -> Path:
    if resume:
        found = sorted(LOGS.glob(f"{name}-*"))
        if not found:
            raise CampaignError(f"--resume: no earlier run of campaign {name} in {LOGS}/ (give --out DIR)")
        return found[-1]
    return LOGS / f"{name}-{dt.datetime.now(dt.UTC):%Y%m%dT%H%M%SZ}"


def fingerprint(campaign: Campaign) -> str:
    ids = "\n".join(c.case_id for c in campaign.cases) + json.dumps(
        campaign.spec.model_dump(mode="json"), sort_keys=True
    )
    return hashlib.sha256(ids.encode()).hexdigest()[:16]


def _prepare_out(campaign: Campaign, out: Path, resume: bool) -> list[dict]:
    """Rows already done (resume), after checking the folder belongs to this campaign."""
    meta = out / "campaign.json"
    fp = fingerprint(campaign)
    if meta.exists():
        old = json.loads(meta.read_text())
        nothing_yet = not (out / J.JOURNAL).exists() and not (out / J.RESULTS).exists()
        if not resume and not (nothing_yet and old.get("fingerprint") == fp):  # e.g. the scheduler was down
            raise CampaignError(
                f"{out}: already holds a run of campaign {old.get('name')}: pass --resume to continue "
                "it, or another --out"
            )
        if old.get("fingerprint") != fp:
            raise CampaignError(
                f"{out}: holds campaign {old.get('name')} with other cases or keys (fingerprint "
                f"{old.get('fingerprint')}, this file {fp}): not resumable; use another --out"
            )
        return J.read_results(out)
    if resume and out.exists() and any(out.iterdir()):
        raise CampaignError(f"--resume {out}: no campaign.json there, not a campaign folder")
    out.mkdir(parents=True, exist_ok=True)
    meta.write_text(
        json.dumps(
            {"name": campaign.name, "fingerprint": fp, "file": str(campaign.path), "cases": len(campaign.cases)},
            indent=1,
        )
    )
    return []


@dataclass
class Outcome:
    summary: dict  # exactly what `campaign --json` prints
    ok: bool  # every check, every checked finding and every run passed
    out: Path
    rows: list[dict]


def _safe(case_id: str) -> str:
    return re.sub(r"[^A-Za-z0-9._=-]+", "_", case_id)


def run_campaign(
    campaign: Campaign,
    out: Path,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    cluster=None,
    progress: Callable[[str], None] | None = None,
) -> Outcome:
    t0 = time.perf_counter()
    out = Path(out)
    before = _prepare_out(campaign, out, resume)
    done_ids = {r["case_id"] for r in before}
    todo = [c for c in campaign.cases if c.case_id not in done_ids]
    resumed = sum(1 for c in campaign.cases if c.case_id in done_ids)
    order = [c.case_id for c in campaign.cases]
    state = {"n": 0}
    jr: list[J.Journal] = []  # opened once the cluster is up: a refused scheduler leaves no journal

    def on_row(row):
        jr[0].append(row)
        state["n"] += 1
        if progress is not None:
            progress(
                f"[{resumed + state['n']}/{len(campaign.cases)}] {row['case_id']}: "
                f"{'FAILED ' + row['error'] if row.get('error') else 'done'} ({row['wall_s']:.2f} s)"
            )

    info = {"scheduler": "this process" if workers == 0 else "embedded", "workers": 1 if workers == 0 else 0}

    def body(c):
        jr.append(J.Journal(out))
        if c is not None:
            info.update(scheduler=c.scheduler, workers=c.workers)
        try:
            run_cases(todo, campaign.spec.timeout_s, cluster=c, on_row=on_row)
        finally:
            jr[0].close()
            J.compact(out, order)
        rows = J.read_results(out)
        failing = _failing_cases(campaign, rows)
        _write_failing_logs(campaign, failing[:MAX_FAILING_LOGS], out, c)
        return rows

    if todo:
        rows = _with_cluster(body, scheduler, workers, cluster)
    else:  # everything was done before: no cluster needed (a missing failing-case log runs here)
        info.update(scheduler="(nothing left to run)", workers=0)
        rows = body(None)
    return _verdicts(campaign, rows, out, resumed, time.perf_counter() - t0, info)


def _failing_cases(campaign: Campaign, rows: list[dict]) -> list[Case]:
    by = {r["case_id"]: r for r in rows}
    bad = {c.case_id for c in case_checks(campaign, by) if not c.passed}
    return [c for c in campaign.cases if c.case_id in bad]


def _write_failing_logs(campaign: Campaign, failing: list[Case], out: Path, cluster) -> None:
    folder = out / "failing"
    todo = [c for c in failing if not (folder / f"{_safe(c.case_id)}.mcap").exists()]
    if not todo:
        return
    folder.mkdir(exist_ok=True)

    def done(i, res):
        if isinstance(res, tuple) and res[1] is not None:
            (folder / f"{_safe(todo[i].case_id)}.mcap").write_bytes(res[1])

    _map(cluster, run_case_logged, todo, done, campaign.spec.timeout_s, cluster.code if cluster else None)


def _verdicts(campaign: Campaign, rows: list[dict], out: Path, resumed: int, wall_s: float, info: dict) -> Outcome:
    from hil.campaign.junit import write_junit
    from hil.campaign.report import write_report

    by = {r["case_id"]: r for r in rows}
    checks = case_checks(campaign, by)
    gf = group_findings(campaign, rows)
    findings = summarize_findings(gf)
    user_checks = [c for c in checks if c.name != "completes"]
    failed = sum(1 for c in campaign.cases if c.case_id in by and by[c.case_id].get("error"))
    done = sum(1 for c in campaign.cases if c.case_id in by)
    summary = {
        "campaign": campaign.name,
        "cases": len(campaign.cases),
        "done": done,
        "resumed": resumed,
        "failed": failed,
        "wall_s": round(wall_s, 3),
        "workers": info["workers"],
        "scheduler": info["scheduler"],
        "findings": [
            {
                k: f[k]
                for k in ("experiment", "claim", "groups", "holds_fraction", "ratio_mean", "ratio_p05", "ratio_p95")
            }
            for f in findings
        ],
        "checks": {"passed": sum(c.passed for c in user_checks), "failed": sum(not c.passed for c in user_checks)},
    }
    ok = (
        failed == 0
        and done == len(campaign.cases)
        and summary["checks"]["failed"] == 0
        and all(f.holds for f in gf if f.checked)
    )
    (out / "summary.json").write_text(
        json.dumps({**summary, "ok": ok, "findings_checked": [f["checked"] for f in findings]}, indent=1)
    )
    write_junit(campaign, checks, gf, by, out / "junit.xml")
    write_report(campaign, rows, gf, findings, summary, out)
    return Outcome(summary, ok, out, rows)
