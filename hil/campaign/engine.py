"""The one way the bench runs many runs: Dask futures of one or more cases each
(hil.campaign.case.run_case; short runs go several to a task, engine.TASK_TARGET_S), rows journalled
as their task finishes, then verdicts, summary.json, junit.xml, report.md and the MCAP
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
from hil.campaign.case import case_timeout_s, run_case, run_case_logged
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


POLL_S = 1.0  # how often the client asks the scheduler which tasks are executing, and for how long

#: Seconds of computing a task should hold. Every Dask task costs the scheduler, the worker and
#: the client a few milliseconds of messages and transitions whatever it computes (3 ms here:
#: `dask_empty_task_ms`, and ~5 ms of the client process's CPU), so runs shorter than this go
#: several to a task, as Dask advises ("make your chunks large enough that operations on those
#: chunks take up 100ms or so", docs.dask.org array best practices): a 20 s inproc run (~30 ms)
#: about ten to a task, a 160 s paper run (~150 ms) three; a run this long or longer (every
#: lockstep run) is a task of its own. It is also how long a finished run's row may wait in its
#: task before it reaches the journal.
TASK_TARGET_S = 0.5


class RunTimedOut(SnorkelError):
    """A run gave no result within its deadline (hung on its worker); the case failed."""


def _run_chunk(fn: Callable, items: list, *args) -> tuple[list, float]:
    """On the worker: fn(item, *args) for each item, and the seconds they took together. An item
    that raises gives its exception as its result; the others still run."""
    t0 = time.perf_counter()
    out: list = []
    for it in items:
        try:
            out.append(fn(it, *args))
        except Exception as err:  # noqa: BLE001 -- that item's result, as its own task would give
            out.append(err)
    return out, time.perf_counter() - t0


@dataclass
class ChunkSizer:
    """How many items the next task takes: as many as fill TASK_TARGET_S at the seconds per item
    measured so far on the workers (one until a first task has come back), but never more than
    leaves two tasks per worker for what remains, so that the workers finish together."""

    workers: int
    target_s: float = TASK_TARGET_S
    items_done: int = 0
    seconds: float = 0.0

    def observe(self, n_items: int, seconds: float) -> None:
        self.items_done += n_items
        self.seconds += seconds

    def size(self, remaining: int) -> int:
        if remaining <= 0:
            return 0
        if self.items_done == 0 or self.seconds <= 0.0:
            return 1
        fill = int(self.target_s / (self.seconds / self.items_done))
        balance = remaining // (2 * max(1, self.workers))
        return max(1, min(fill, balance, remaining))


@dataclass
class MapStats:
    """How _map cut the items into Dask tasks."""

    tasks: int = 0
    largest_task: int = 0  # items in the largest task
    rerun_alone: int = 0  # items of tasks of several that hung or were lost, run again one per task


def _map(
    cluster,
    fn: Callable,
    items: list,
    on_done: Callable[[int, object], None],
    *args,
    deadlines_s: list[float] | None = None,
) -> MapStats:
    """fn(item, *args) for every item, on_done(index, result) as each finishes.

    On a cluster, items go to Dask in tasks of one or more (ChunkSizer), two tasks per worker
    kept in flight, results gathered in batches as tasks finish. `deadlines_s[i]`: a task
    executing longer than the sum of its items' deadlines on its worker is cancelled and that
    worker restarted (its thread is stuck: Python cannot stop it; a worker without a nanny cannot
    be restarted, and says so); a task of one item gives that item a RunTimedOut, a task of
    several puts its items back to run one per task, so that the hung one is named and the others
    complete. A task of several lost with its worker is run again the same way. Ctrl-C /
    SIGTERM (KeyboardInterrupt) cancels every task not yet done and re-raises."""
    stats = MapStats()
    if cluster is None:
        for i, it in enumerate(items):
            on_done(i, fn(it, *args))
        return stats
    if not items:
        return stats
    import queue
    from collections import deque

    client = cluster.client
    name = getattr(fn, "__name__", "task")
    token = time.time_ns()
    sizer = ChunkSizer(max(1, cluster.workers))
    todo: deque[int] = deque(range(len(items)))  # indices not yet submitted
    alone: deque[int] = deque()  # indices from a task of several that hung or was lost: one per task
    pending: dict = {}  # key -> future
    members: dict = {}  # key -> indices of its items
    finished: queue.SimpleQueue = queue.SimpleQueue()
    in_flight = 2 * max(1, cluster.workers)

    def submit(idx: list[int]) -> None:
        key = f"{name}-{idx[0]}x{len(idx)}-{token}-{stats.tasks}"
        f = client.submit(_run_chunk, fn, [items[i] for i in idx], *args, key=key, pure=False)
        stats.tasks += 1
        stats.largest_task = max(stats.largest_task, len(idx))
        pending[key], members[key] = f, idx
        f.add_done_callback(finished.put)

    def top_up() -> None:
        while len(pending) < in_flight and (alone or todo):
            if alone:
                submit([alone.popleft()])
            else:
                n = sizer.size(len(todo))
                submit([todo.popleft() for _ in range(n)])

    def retry_alone_or_fail(key: str, err: BaseException) -> None:
        idx = members.pop(key)
        if len(idx) > 1:
            alone.extend(idx)
            stats.rerun_alone += len(idx)
        else:
            on_done(idx[0], err)

    def executing_s(dask_scheduler=None):
        """On the scheduler: {key: (worker, seconds executing)} from the workers' heartbeats,
        aged past the last one (a worker whose event loop is stuck still ages). Nested, so that
        cloudpickle sends it by value: the scheduler's host needs no snorkel-hil."""
        import time as _t

        now = _t.time()
        return {
            ts.key: (ws.address, d + max(0.0, now - ws.last_seen))
            for ws in dask_scheduler.workers.values()
            for ts, d in ws.executing.items()
        }

    last_poll = time.monotonic()
    try:
        top_up()
        while pending:
            batch = []
            try:
                batch.append(finished.get(timeout=POLL_S if deadlines_s else None))
                while True:
                    batch.append(finished.get_nowait())
            except queue.Empty:
                pass
            batch = [f for f in batch if f.key in pending]
            for f in batch:
                del pending[f.key]
            ok = [f for f in batch if f.status == "finished"]
            results: list = []
            if ok:
                try:
                    results = client.gather(ok)
                except Exception:  # noqa: BLE001 -- a result lost with its worker: one by one
                    results = []
                    for f in ok:
                        try:
                            results.append(f.result())
                        except Exception as err:  # noqa: BLE001
                            results.append(err)
            for f, res in zip(ok, results):
                if isinstance(res, BaseException):
                    retry_alone_or_fail(f.key, res)
                    continue
                outs, seconds = res
                idx = members.pop(f.key)
                sizer.observe(len(idx), seconds)
                for i, out in zip(idx, outs):
                    on_done(i, out)
            for f in batch:
                if f.status != "finished":
                    try:
                        err = f.exception()
                    except Exception as e:  # noqa: BLE001 -- cancelled, lost: the case failed
                        err = e
                    retry_alone_or_fail(f.key, err)
                f.release()
            if deadlines_s and pending and time.monotonic() - last_poll >= POLL_S:
                last_poll = time.monotonic()
                executing = client.run_on_scheduler(executing_s)
                deadline_s = {k: sum(deadlines_s[i] for i in members[k]) for k in pending}
                for key, err in _expire(client, executing, pending, deadline_s):
                    if len(members[key]) == 1:
                        i = members[key][0]
                        err = RunTimedOut(f"timed out after {deadlines_s[i]:g} s ({err})")
                    retry_alone_or_fail(key, err)
            top_up()
    except BaseException:
        client.cancel(list(pending.values()))
        raise
    return stats


def _expire(client, executing: dict, pending: dict, deadline_s: dict) -> list[tuple[str, RunTimedOut]]:
    """Cancel every pending task executing past its deadline and restart its worker; the keys
    expired, each with what was seen (seconds executing, worker, whether it was restarted)."""
    stuck: dict[str, list] = {}
    for key, (worker, elapsed) in executing.items():
        if key in pending and elapsed > deadline_s[key]:
            stuck.setdefault(worker, []).append((key, elapsed))
    expired = []
    for worker, keys in stuck.items():
        futs = [pending.pop(k) for k, _ in keys]
        client.cancel(futs)  # first, or the restart would run them again elsewhere
        note = _restart_stuck_worker(client, worker)
        for (key, elapsed), f in zip(keys, futs):
            expired.append((key, RunTimedOut(f"no result after {elapsed:.1f} s on {worker}; {note}")))
            f.release()
    return expired


#: Seconds a stuck worker's nanny has to bring a new worker process up.
RESTART_WAIT_S = 60.0


async def _exit_worker_process() -> None:
    """Run by client.run on a worker's event loop (its executor thread is the stuck one); a
    coroutine, since client.run(wait=False) takes only those."""
    import os

    os._exit(70)


def _restart_stuck_worker(client, worker: str) -> str:
    """End a worker whose thread is stuck, so that its nanny starts a new one; wait for that one.

    The worker process is ended from its own event loop (client.run), and the nanny restarts a
    worker that died as it restarts a crashed one. Not Client.restart_workers: that asks the worker
    to close, kills it 4 s later, and under load its scheduler-side timeout could close the nanny
    itself (dask/distributed#7312), leaving the cluster without that worker for good."""
    workers = client.scheduler_info()["workers"]
    if not workers.get(worker, {}).get("nanny"):
        return "its worker could not be restarted (no nanny: restart it by hand)"
    before = set(workers)
    try:
        client.run(_exit_worker_process, workers=[worker], wait=False)
    except Exception as err:  # noqa: BLE001 - reported in the case's error, the campaign goes on
        return f"its worker could not be restarted ({type(err).__name__}: {err})"
    deadline = time.monotonic() + RESTART_WAIT_S
    while time.monotonic() < deadline:
        now = set(client.scheduler_info()["workers"])
        if worker not in now and len(now) >= len(before):
            return "its worker was restarted"
        time.sleep(0.1)
    return f"its worker could not be restarted (no new worker within {RESTART_WAIT_S:g} s)"


def _with_cluster(body: Callable, scheduler, workers, cluster):
    if cluster is not None or workers == 0:
        return body(cluster)
    from hil.campaign.cluster import open_cluster

    with open_cluster(scheduler, workers) as c:
        return body(c)


def _deadlines(cases: list[Case]) -> list[float]:
    """The client's deadline per case: 10 % + 2 s past its timeout_s, so that the worker's own
    timeout (hil.campaign.case: a failed case, worker kept) fires first; the client's is for runs
    that hang where no check can run (a blocked read, a stuck C call)."""
    return [1.1 * case_timeout_s(c) + 2.0 for c in cases]


def run_cases(
    cases: list[Case],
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
        lambda c: _map(c, run_case, list(cases), done, None, c.code if c else None, deadlines_s=_deadlines(cases)),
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
    interrupted: bool = False  # stopped by Ctrl-C / SIGTERM: outputs cover the runs done; --resume completes it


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

    interrupted: list[bool] = []

    def body(c):
        jr.append(J.Journal(out))
        if c is not None:
            info.update(scheduler=c.scheduler, workers=c.workers)
        try:
            run_cases(todo, cluster=c, on_row=on_row)
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM (drivers.cli): outputs for the runs done so far
            interrupted.append(True)
        finally:
            jr[0].close()
            J.compact(out, order)
        rows = J.read_results(out)
        if not interrupted:
            failing = _failing_cases(campaign, rows)
            _write_failing_logs(campaign, failing[:MAX_FAILING_LOGS], out, c)
        return rows

    if todo:
        rows = _with_cluster(body, scheduler, workers, cluster)
    else:  # everything was done before: no cluster needed (a missing failing-case log runs here)
        info.update(scheduler="(nothing left to run)", workers=0)
        rows = body(None)
    return _verdicts(campaign, rows, out, resumed, time.perf_counter() - t0, info, bool(interrupted))


def _failing_cases(campaign: Campaign, rows: list[dict]) -> list[Case]:
    """Cases whose log is worth recording again: failed, but not hung (a hung run would hang
    again, and its worker be restarted again, for no log)."""
    by = {r["case_id"]: r for r in rows}
    bad = {c.case_id for c in case_checks(campaign, by) if not c.passed}
    hung = {cid for cid, r in by.items() if str(r.get("error") or "").startswith(RunTimedOut.__name__)}
    return [c for c in campaign.cases if c.case_id in bad - hung]


def _write_failing_logs(campaign: Campaign, failing: list[Case], out: Path, cluster) -> None:
    folder = out / "failing"
    todo = [c for c in failing if not (folder / f"{_safe(c.case_id)}.mcap").exists()]
    if not todo:
        return
    folder.mkdir(exist_ok=True)

    def done(i, res):
        if isinstance(res, tuple) and res[1] is not None:
            (folder / f"{_safe(todo[i].case_id)}.mcap").write_bytes(res[1])

    _map(cluster, run_case_logged, todo, done, cluster.code if cluster else None, deadlines_s=_deadlines(todo))


def _verdicts(
    campaign: Campaign, rows: list[dict], out: Path, resumed: int, wall_s: float, info: dict, interrupted: bool = False
) -> Outcome:
    from hil.campaign.junit import write_junit
    from hil.campaign.report import write_report

    by = {r["case_id"]: r for r in rows}
    not_run = "not run: the campaign was interrupted (--resume completes it)" if interrupted else "not run"
    checks = case_checks(campaign, by, not_run)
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
    if interrupted:
        summary["incomplete"] = True  # only then: the keys `campaign --json` prints are the issue's
    ok = (
        failed == 0
        and done == len(campaign.cases)
        and summary["checks"]["failed"] == 0
        and all(f.holds for f in gf if f.checked)
    )
    (out / "summary.json").write_text(
        json.dumps(
            {
                **summary,
                "ok": ok,
                "incomplete": interrupted,
                "findings_checked": [f["checked"] for f in findings],
            },
            indent=1,
        )
    )
    write_junit(campaign, checks, gf, by, out / "junit.xml")
    write_report(campaign, rows, gf, findings, summary, out)
    return Outcome(summary, ok, out, rows, interrupted)
