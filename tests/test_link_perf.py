"""`perf --suite link` runs and reports its keys (numbers are measurements, not checks)."""

import math

from hil.commands.perf import SUITES


def test_perf_link_suite_keys():
    assert SUITES["link"][0] == "hil.perf_link:run"
    from hil.perf_link import run

    out = run()
    for k in (
        "telemetry_latency_ms_p50",
        "telemetry_latency_ms_p99",
        "zenoh_baseline_latency_ms_p99",
        "telemetry_msgs_per_s",
    ):
        assert math.isfinite(out[k]) and out[k] > 0, (k, out)
    assert out["telemetry_latency_ms_p50"] <= out["telemetry_latency_ms_p99"]
    assert out["telemetry_latency_lost"] == 0  # clean tether at 50 Hz
    print(out)
