"""The station measuring itself (`snorkel-hil station --measure-s S`, what `perf --suite tui` starts).

The app runs headless (Textual's ``App.run_test``, a 160 x 48 screen) with its real
``LinkClient`` on the vehicle's endpoint; after link-up and a 1 s warm-up it measures for the
given seconds (set-up excluded) and returns, all from inside this process:

- ``tui_telemetry_age_ms_p99``: at every redraw, wall clock now minus the vehicle stamp of the
  control sample on screen (same host clock), 99th percentile, ms;
- ``tui_redraw_hz``: redraws per second of the timer-driven redraw (the DOF numbers; the plots
  at ``plot_hz``, measured as ``tui_plot_hz``; the thrusters table rebuilt at ``table_hz`` when its
  text changed, ``tui_table_hz``);
- ``tui_cpu_fraction``: this process's CPU time (UI thread, link thread, Zenoh threads) over wall
  time; 1.0 = one core;
- ``tui_telemetry_rate_hz``: control telemetry samples the station received per second in the
  window (the vehicle publishes one per control step it is asked to: 50 Hz in the suite).
"""

from __future__ import annotations

import time
from typing import Any

from drivers.link.config import LinkConfig


def p99(xs: list[float]) -> float:
    if not xs:
        return float("nan")
    s = sorted(xs)
    return s[min(len(s) - 1, int(round(0.99 * (len(s) - 1))))]


async def measure(vid: str, link: LinkConfig, seconds: float, warmup_budget_s: float = 15.0) -> dict[str, Any]:
    """Measure for ``seconds`` after link-up and 1 s warm-up (link-up within ``warmup_budget_s``)."""
    from drivers.errors import LinkError
    from station.app import StationApp

    ages: list[float] = []

    def sample(app: StationApp) -> None:
        st = app.model.control_stamp_ns()
        if st and app.model.link_up():
            ages.append((time.time_ns() - st) / 1e6)

    app = StationApp(vid, link=link, on_redraw=sample)
    async with app.run_test(size=(160, 48)) as pilot:
        t0 = time.monotonic()
        while not app.model.link_up():
            if time.monotonic() - t0 > warmup_budget_s:
                raise LinkError(
                    f"station --measure-s: the vehicle's telemetry never arrived within {warmup_budget_s:g} s"
                )
            await pilot.pause(0.05)
        await pilot.pause(1.0)  # warm-up
        ages.clear()
        plots = app.query("BraillePlot")
        table = app.query_one("ThrustersTable")
        p0, tb0 = sum(p.renders for p in plots), table.renders
        controls = app.client.received_by_kind if app.client is not None else {}
        r0, c0, w0, n0 = app.redraws, time.process_time(), time.monotonic(), controls.get("control", 0)
        await pilot.pause(seconds)
        r1, c1, w1, n1 = app.redraws, time.process_time(), time.monotonic(), controls.get("control", 0)
        p1, tb1 = sum(p.renders for p in plots), table.renders
        received = app.client.received if app.client is not None else 0
    wall = w1 - w0
    return {
        "tui_telemetry_age_ms_p99": p99(ages),
        "tui_redraw_hz": (r1 - r0) / wall,
        "tui_cpu_fraction": (c1 - c0) / wall,
        "tui_plot_hz": (p1 - p0) / max(1, len(plots)) / wall,
        "tui_table_hz": (tb1 - tb0) / wall,
        "tui_measured_s": wall,
        "tui_telemetry_samples": received,
        "tui_telemetry_rate_hz": (n1 - n0) / wall,
    }
