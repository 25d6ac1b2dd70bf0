"""`snorkel-hil perf --suite can --json`: every key of issue 3 is there and plausible, within 60 s."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_bus_rig import ENV, ROOT, TRANSPORT, needs_bus, say_transport, snorkel  # noqa: E402

KEYS = (
    "lockstep_realtime_factor",
    "lockstep_transport",
    "bus_frames_per_s",
    "vehicle_latency_ms_p50",
    "vehicle_latency_ms_p99",
    "inproc_latency_ms_p99",
)


@pytest.mark.hil
@pytest.mark.slow
@needs_bus
def test_perf_can_suite(record_property):
    say_transport(record_property, "perf --suite can")
    p = subprocess.run(
        snorkel() + ["perf", "--suite", "can", "--json"], capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=120
    )
    assert p.returncode == 0, p.stderr  # perf itself exits 1 past the suite's time budget
    out = json.loads(p.stdout)
    print(json.dumps(out, indent=1))
    for k in KEYS:
        assert k in out, k
        record_property(k, out[k])
    assert out["lockstep_transport"] == f"lockstep-{TRANSPORT}"
    for k in KEYS:
        if k != "lockstep_transport":
            assert math.isfinite(out[k]) and out[k] > 0, (k, out[k])
    assert out["vehicle_latency_ms_p50"] <= out["vehicle_latency_ms_p99"]
    assert out["inproc_latency_ms_p99"] < out["vehicle_latency_ms_p99"]
