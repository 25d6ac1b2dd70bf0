"""`snorkel-hil perf [--suite NAME|all] [--json] [--compare OLD.json]`: benchmarks, one JSON object.

Suites are registered by name -> ("module:function", time budget s) and imported lazily (a suite is
a registry entry, not a code edit); each function takes no arguments and returns a dict of JSON
keys, all merged into one object. Every suite runs in a child process of its own (`python -m
hil.commands.perf --child NAME`), so one suite's imports, caches and threads never flatter or slow
the next, and a suite that overruns its budget is stopped there (its whole process group) instead of
returning partial figures. Each suite's outcome is under "suites": {name: {"status": ok | failed |
missing | over_budget, "wall_s", "budget_s", "error"}}; any outcome but ok makes the exit status 1,
with no suite as with one. A real-time factor's baseline, measured in the same run, is the key
`<figure>_baseline`. Numbers are measurements of this machine, not checks.

--compare OLD.json (the --json output of an earlier run, e.g. of the parent commit on the same
machine): after the run, every numeric figure beside the stored one and their ratio now/stored.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hil.errors import UsageError

SUITES: dict[str, tuple[str, float]] = {
    "core": ("hil.perf_core:run", 60.0),
    "jit": ("hil.perf_jit:run", 150.0),
    "can": ("hil.perf_can:run", 120.0),
    "link": ("hil.perf_link:run", 60.0),
    "tui": ("hil.perf_tui:run", 75.0),
    "log": ("hil.commands.perf:log_suite", 60.0),
    "campaign": ("hil.campaign.perf:run", 180.0),
    "replay": ("hil.replay.perf:run", 120.0),
    "campaign-1000": ("hil.campaign.perf:run_1000", 900.0),
}
#: Suites too long for every run: only by name (`--suite campaign-1000`), not in `all`.
OPT_IN: frozenset[str] = frozenset({"campaign-1000"})


class SuiteUnavailable(UsageError):
    """A registered suite's module or function does not exist (yet)."""


def log_suite() -> dict[str, float]:
    """Issue 6 (<= 60 s, ~12 s here): the recorder's throughput against mcap's raw writer on the
    same messages (hil.perf_log.bench_recorder, 5 s budget) and the time `review` takes for a
    10-minute log (hil.perf_review: a recorded 10 min in-process run -> .rrd, the review a process)."""
    from hil.perf_log import bench_recorder, bench_vehicle_recording
    from hil.perf_review import review_seconds_for_10min

    out: dict[str, float] = dict(bench_recorder(n=50_000, seconds=5.0))
    out.update(review_seconds_for_10min())
    out.update(bench_vehicle_recording())  # issue 12: the input record's cost in the vehicle loop
    return out


def resolve(name: str, target: str | None = None) -> Callable[[], dict[str, Any]]:
    """The function of suite `name` ("module:function", default: its SUITES entry)."""
    target = target or SUITES[name][0]
    mod_name, _, func = target.partition(":")
    try:
        mod = importlib.import_module(mod_name)
    except ModuleNotFoundError as err:
        # only "the suite's own module is missing" means not available; a missing dependency
        # inside an existing module is a real failure and propagates
        if err.name is not None and (mod_name == err.name or mod_name.startswith(err.name + ".")):
            raise SuiteUnavailable(f"suite '{name}': module {mod_name} does not exist yet") from err
        raise
    fn = getattr(mod, func, None)
    if fn is None:
        raise SuiteUnavailable(f"suite '{name}': {mod_name} has no function {func}()")
    return fn


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--suite",
        choices=(*SUITES, "all"),
        default="all",
        help="one suite, or all (default; all but the opt-in campaign-1000); a failed, missing or over-budget "
        "suite exits 1",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--compare",
        default=None,
        metavar="OLD.json",
        help="print every figure beside the one stored in OLD.json (perf --json output) and the ratio",
    )


# --------------------------------------------------------------------------- one suite, in a child
def _child(name: str, target: str, result_path: str) -> int:
    """Run suite `name` (its "module:function") here; write {"status", "figures"|"error"} to result_path."""
    try:
        fn = resolve(name, target)
    except SuiteUnavailable as err:
        res: dict[str, Any] = {"status": "missing", "error": str(err)}
    else:
        try:
            res = {"status": "ok", "figures": fn()}
        except Exception as err:  # noqa: BLE001 - the suite's failure is its result, reported by the parent
            res = {"status": "failed", "error": f"{type(err).__name__}: {err}"}
    Path(result_path).write_text(json.dumps(res))
    return 0


def run_suite(name: str, budget_s: float | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
    """(figures, outcome) of one suite run in a child process within its budget (default: SUITES')."""
    import tempfile

    budget = SUITES[name][1] if budget_s is None else budget_s
    with tempfile.TemporaryDirectory(prefix="snorkel-perf-") as d:
        result = Path(d) / "result.json"
        t0 = time.perf_counter()
        p = subprocess.Popen(
            [sys.executable, "-m", "hil.commands.perf", "--child", name, SUITES[name][0], str(result)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        try:
            _, err = p.communicate(timeout=budget)
        except subprocess.TimeoutExpired:
            _stop_group(p)
            wall = time.perf_counter() - t0
            return {}, {
                "status": "over_budget",
                "wall_s": wall,
                "budget_s": budget,
                "error": f"stopped after {wall:.1f} s: over its {budget:.0f} s budget (no figures kept)",
            }
        except BaseException:  # Ctrl-C / SIGTERM of perf: its suite stops too
            _stop_group(p)
            raise
        wall = time.perf_counter() - t0
        _stop_group(p)  # whatever the suite left running in its group
        outcome: dict[str, Any] = {"wall_s": wall, "budget_s": budget}
        if not result.exists():
            last = err.strip().splitlines()[-1] if err.strip() else ""
            outcome.update(status="failed", error=f"suite process exited {p.returncode} without a result: {last}")
            return {}, outcome
        res = json.loads(result.read_text())
    outcome["status"] = res["status"]
    if res["status"] != "ok":
        outcome["error"] = res["error"]
        return {}, outcome
    return res["figures"], outcome


def _group_members(pgid: int) -> list[int]:
    """Live (not zombie) processes of process group ``pgid``, read from /proc."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except (FileNotFoundError, ProcessLookupError, IndexError):
                continue
            if fields[0] != "Z" and int(fields[2]) == pgid:
                out.append(int(d.name))
    return out


def _stop_group(p: subprocess.Popen) -> None:
    """SIGTERM the suite's process group, SIGKILL what outlives 5 s, and return only once no
    member of the group is left (a grandchild may outlive the suite's own process)."""
    try:
        os.killpg(p.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    try:
        p.wait(5)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
    deadline = time.monotonic() + 5.0
    while _group_members(p.pid) and time.monotonic() < deadline:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            return
        time.sleep(0.01)


def interpreter() -> dict[str, str]:
    """Which CPython measured: its build decides a figure as much as the code does (the Makefile's
    choice of interpreter, docs/performance.md "The interpreter")."""
    import platform

    return {
        "executable": os.path.realpath(getattr(sys, "_base_executable", sys.executable)),
        "version": platform.python_version(),
        "build": " ".join(platform.python_build()),
        "compiler": platform.python_compiler(),
    }


def run_suites(names: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {"interpreter": interpreter()}
    suites: dict[str, Any] = {}
    for name in names:
        figures, outcome = run_suite(name)
        clash = sorted(k for k in figures if k in out)
        if clash:  # one key, one figure: a suite must not overwrite an earlier suite's figure
            outcome = {**outcome, "status": "failed", "error": f"reports {clash}, already reported by an earlier suite"}
            figures = {}
        out.update(figures)
        if outcome["status"] == "ok":
            out[f"{name}_suite_wall_s"] = outcome["wall_s"]
        suites[name] = outcome
    out["suites"] = suites
    return out


# --------------------------------------------------------------------------- comparison
def load_stored(path: str) -> dict[str, Any]:
    try:
        data = json.loads(Path(path).read_text())
    except OSError as err:
        raise UsageError(f"--compare: cannot read {path}: {err.strerror or err}") from err
    except json.JSONDecodeError as err:
        raise UsageError(f"--compare: {path} is not JSON (expected `perf --json` output): {err}") from err
    if not isinstance(data, dict):
        raise UsageError(f"--compare: {path}: expected a JSON object of figures, got {type(data).__name__}")
    return data


def _number(v: Any) -> float | None:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def compare(now: dict[str, Any], stored: dict[str, Any]) -> list[tuple[str, float | None, float | None, float | None]]:
    """(figure, now, stored, now/stored) for every numeric figure in either; None where absent."""
    rows = []
    for key in list(now) + [k for k in stored if k not in now]:
        a, b = _number(now.get(key)), _number(stored.get(key))
        if a is None and b is None:
            continue
        ratio = a / b if a is not None and b not in (None, 0.0) else None
        rows.append((key, a, b, ratio))
    return rows


def _fmt(v: float | None) -> str:
    if v is None:
        return "-"
    return f"{v:.4g}" if math.isfinite(v) else str(v)


# --------------------------------------------------------------------------- command
def run(args: argparse.Namespace) -> int:
    names = [n for n in SUITES if n not in OPT_IN] if args.suite == "all" else [args.suite]
    stored = load_stored(args.compare) if args.compare else None  # a bad file fails before the run
    out = run_suites(names)
    if args.suite != "all" and out["suites"][args.suite]["status"] == "missing":
        raise SuiteUnavailable(out["suites"][args.suite]["error"])
    bad = {n: o for n, o in out["suites"].items() if o["status"] != "ok"}
    if args.json and stored is None:
        print(json.dumps(out, indent=2))
    elif stored is not None:
        if args.json:
            print(
                json.dumps(
                    {
                        "now": out,
                        "compare": [dict(figure=k, now=a, stored=b, ratio=r) for k, a, b, r in compare(out, stored)],
                    },
                    indent=2,
                )
            )
        else:
            print(f"{'figure':<40} {'now':>12} {'stored':>12} {'now/stored':>11}")
            for k, a, b, r in compare(out, stored):
                print(f"{k:<40} {_fmt(a):>12} {_fmt(b):>12} {_fmt(r):>11}")
    else:
        for k, v in out.items():
            if k == "interpreter":
                print(f"{k:<40} {v['executable']} (Python {v['version']}, {v['build']})")
                continue
            if k == "suites":
                continue
            if isinstance(v, float):
                print(f"{k:<40} {v:>14.3f}")
            else:
                print(f"{k:<40} {v!s:>14}")
    for name, o in bad.items():
        print(f"perf: suite '{name}' {o['status'].replace('_', ' ')}: {o.get('error', '')}", file=sys.stderr)
    sys.stdout.flush()
    return 1 if bad else 0


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "--child":
        sys.exit(_child(sys.argv[2], sys.argv[3], sys.argv[4]))
    print("usage: snorkel-hil perf (this module's --child is for perf itself)", file=sys.stderr)
    sys.exit(2)
