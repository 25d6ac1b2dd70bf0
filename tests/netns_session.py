"""Test support: run a session script in a private network namespace and read its result.

The namespace has only ``lo``, with 224.0.0.0/4 routed through it, so the udp_multicast CAN bus
and every Zenoh endpoint of the session stay on this machine (``SNORKEL_NETNS=1`` tells the
bench's commands they are already inside it).  The script prints one ``RESULT {json}`` line.
"""

from __future__ import annotations

import json
import subprocess
import sys
import traceback
from collections.abc import Callable
from pathlib import Path

import pytest

SETUP = 'ip link set lo up && ip route add 224.0.0.0/4 dev lo && exec env SNORKEL_NETNS=1 "$@"'


def run_session(script: Path, *args: str, timeout_s: float) -> dict:
    """The ``RESULT`` object the script printed; fails with the script's output tail if none."""
    r = subprocess.run(
        ["unshare", "--net", "--", "sh", "-c", SETUP, "x", sys.executable, str(script), *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
    if not line and "Operation not permitted" in r.stderr:
        pytest.skip("cannot create a network namespace here (unshare --net needs root)")
    assert line, r.stdout[-2000:] + r.stderr[-3000:]
    return json.loads(line[0][7:])


def during_run(fn: Callable[[], None], out: dict, key: str) -> Callable[[list, object], None]:
    """A ``during(procs, runner)`` for hil.bench_run.RecordedBusRun.run (in a session script): runs
    ``fn()`` while the run goes on, reports its failure in ``out[key]`` (and its traceback), then
    waits for the run to end."""

    def during(procs: list, runner) -> None:
        try:
            fn()
        except Exception as err:  # noqa: BLE001 - reported in RESULT
            out[key] = f"{type(err).__name__}: {err}"
            out["traceback"] = traceback.format_exc()
        runner.join()

    return during
