"""Suites for tests/test_perf_command.py: what `perf` must do with a suite that works, fails,
overruns its budget or leaves a process behind (the machinery, not any benchmark)."""

from __future__ import annotations

import os
import subprocess
import sys
import time


def ok() -> dict:
    return {"fake_rate_per_s": 200.0, "fake_label": "x"}


def fails() -> dict:
    raise RuntimeError("the fake bench broke")


def slow() -> dict:
    time.sleep(30)
    return {"never_reported": 1.0}


def leaves_a_child() -> dict:
    p = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    with open(os.environ["PERF_FAKE_PID_FILE"], "w") as f:  # for the test to check
        f.write(str(p.pid))
    time.sleep(30)
    return {}
