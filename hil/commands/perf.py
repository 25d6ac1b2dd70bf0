"""`snorkel-hil perf [--suite core|can|link|tui|log|campaign|all] [--json]`: benchmarks, one JSON object.

Suites are registered by name -> "module:function" and imported lazily (style.md #3); each
function takes no arguments and returns a dict of JSON keys, all merged into one object. A later
issue adds its suite with one line here. With no suite (or `all`) every suite runs; a suite
whose module is not there yet is reported as {"skipped": reason}. Naming such a suite with
--suite is an error (exit 2, one line). Numbers are measurements of this machine, not checks.
"""
from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from collections.abc import Callable
from typing import Any

from hil.errors import UsageError

SUITES: dict[str, str] = {
    "core": "hil.perf_core:run",
    "can": "hil.perf_can:run",
    "link": "hil.perf_link:run",
    "tui": "station.perf_tui:run",
    "log": "hil.commands.perf:log_suite",
    "campaign": "hil.campaign.perf:run",
    "replay": "hil.replay.perf:run",
}


class SuiteUnavailable(UsageError):
    """A registered suite's module or function does not exist (yet)."""


def log_suite() -> dict[str, float]:
    """Issue 6 (<= 60 s, ~12 s here): the recorder's throughput against mcap's raw writer on the
    same messages (hil.perf_log.bench_recorder, 5 s budget) and the time `review` takes for a
    10-minute log (station.review.review_seconds_for_10min: a synthetic 10 min run log -> .rrd)."""
    from hil.perf_log import bench_recorder
    from station.review import review_seconds_for_10min

    out: dict[str, float] = dict(bench_recorder(n=50_000, seconds=5.0))
    out["review_s_per_10min"] = review_seconds_for_10min()
    return out


def resolve(name: str) -> Callable[[], dict[str, Any]]:
    target = SUITES[name]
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
    p.add_argument("--suite", choices=(*SUITES, "all"), default="all",
                   help="one suite, or all (default); missing suites are reported as skipped under all")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run_suites(names: list[str], strict: bool) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name in names:
        try:
            fn = resolve(name)
        except SuiteUnavailable as err:
            if strict:
                raise
            out[name] = {"skipped": str(err)}
            continue
        t0 = time.perf_counter()
        res = fn()
        out.update(res)
        out[f"{name}_suite_wall_s"] = time.perf_counter() - t0
    return out


def run(args: argparse.Namespace) -> int:
    names = list(SUITES) if args.suite == "all" else [args.suite]
    out = run_suites(names, strict=args.suite != "all")
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    for k, v in out.items():
        if isinstance(v, dict):
            print(f"{k:<32} skipped: {v.get('skipped', v)}")
        elif isinstance(v, float):
            print(f"{k:<32} {v:>14.3f}")
        else:
            print(f"{k:<32} {v!s:>14}")
    sys.stdout.flush()
    return 0
