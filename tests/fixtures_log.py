"""Synthetic but realistic run logs for the review and log-metrics tests.

The log is written with drivers.recorder.Recorder (via station.review.write_synthetic_log) on
the link keys snorkel/<vehicle-id>/{control,thrusters,nodes,bus,mode,events,truth,can} with
the real protobuf messages, truth at every control instant, and the 'run' metadata record
that station.log_metrics documents.  The returned SyntheticRun holds the arrays written.
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterable

from station.review import SyntheticRun, write_synthetic_log

VEHICLE_ID = "fixture-7"
KINDS = ("control", "thrusters", "nodes", "bus", "mode", "events", "truth", "can")


def run_log(folder: Path, duration_s: float = 30.0, *, omit: Iterable[str] = (), name: str = "run.mcap",
            **kw) -> SyntheticRun:
    """Write a synthetic run log into ``folder``; ``omit`` drops link kinds (e.g. ("truth",))."""
    return write_synthetic_log(folder / name, duration_s, vehicle_id=VEHICLE_ID, omit=omit, **kw)


def topic(kind: str) -> str:
    from drivers.link.keys import key

    return key(VEHICLE_ID, kind)
