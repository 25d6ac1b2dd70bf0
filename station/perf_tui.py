"""`snorkel-hil perf --suite tui`: does the station keep up with 50 Hz telemetry?

The fake vehicle runs as its own process (so its CPU is not counted) publishing at 50 Hz on
loopback; the station app runs headless in this process via ``App.run_test`` with its real
``LinkClient``.  Measured over ``budget_s`` (capped at 60 s, minus set-up):

- ``tui_telemetry_age_ms_p99``: at every redraw, wall clock now minus the vehicle stamp of the
  control sample on screen (same host clock), 99th percentile, ms;
- ``tui_redraw_hz``: redraws per second of the timer-driven redraw;
- ``tui_cpu_fraction``: this process's CPU time (UI thread, link thread, Zenoh threads) over
  wall time; 1.0 = one core.
"""
from __future__ import annotations

import asyncio
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from drivers.link.config import LinkConfig
from drivers.link.testing import free_port, unique_vehicle_id

ROOT = Path(__file__).resolve().parents[1]


def _p99(xs: list[float]) -> float:
    if not xs:
        return float("nan")
    s = sorted(xs)
    return s[min(len(s) - 1, int(round(0.99 * (len(s) - 1))))]


async def _measure(vid: str, endpoint: str, seconds: float) -> dict[str, Any]:
    from station.app import StationApp

    ages: list[float] = []

    def sample(app: StationApp) -> None:
        st = app.model.control_stamp_ns()
        if st and app.model.link_up():
            ages.append((time.time_ns() - st) / 1e6)

    app = StationApp(vid, link=LinkConfig("station", vid, connect=(endpoint,)), on_redraw=sample)
    async with app.run_test(size=(160, 48)) as pilot:
        t0 = time.monotonic()
        while not app.model.link_up():
            if time.monotonic() - t0 > 15:
                raise RuntimeError("perf tui: the fake vehicle's telemetry never arrived")
            await pilot.pause(0.05)
        await pilot.pause(1.0)  # warm-up
        ages.clear()
        r0, c0, w0 = app.redraws, time.process_time(), time.monotonic()
        await pilot.pause(seconds)
        r1, c1, w1 = app.redraws, time.process_time(), time.monotonic()
        received = app.client.received if app.client is not None else 0
    wall = w1 - w0
    return {
        "tui_telemetry_age_ms_p99": _p99(ages),
        "tui_redraw_hz": (r1 - r0) / wall,
        "tui_cpu_fraction": (c1 - c0) / wall,
        "tui_measured_s": wall,
        "tui_telemetry_samples": received,
    }


def run(budget_s: float = 60.0) -> dict[str, Any]:
    """Run the suite within ``budget_s`` seconds (at most 60) and return its JSON keys."""
    budget_s = min(60.0, budget_s)
    vid = unique_vehicle_id("perf-tui")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", "station.fake_vehicle", "--vehicle", vid, "--listen", endpoint,
                             "--rate", "50", "--armed"], cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline() if proc.stdout else ""
        if "fake vehicle" not in line:
            raise RuntimeError(f"perf tui: the fake vehicle did not start (exit {proc.poll()})")
        seconds = max(3.0, budget_s - 8.0)
        out = asyncio.run(_measure(vid, endpoint, seconds))
    finally:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    out["tui_telemetry_rate_hz"] = 50.0
    return out


if __name__ == "__main__":  # pragma: no cover
    import json

    print(json.dumps(run(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0), indent=2))
