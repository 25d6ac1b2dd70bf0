"""`snorkel-hil perf --suite tui`: does the station keep up with 50 Hz telemetry?

Against the REAL vehicle when this machine can give it a private network namespace (root and
``unshare``): `snorkel-hil world` and `snorkel-hil vehicle` processes on the udp bus with
``--control-period 0.02 --telemetry-hz 50`` (the paper's 100 ms loop would give only 10 Hz), the
vehicle armed (headless link: no failsafe), the app connected straight to the vehicle's endpoint.
Otherwise (or with ``SNORKEL_PERF_TUI_SIL=1``) the same vehicle software in the loop
(hil/vehicle_sil.py: the world in the vehicle's process, no bus) at 50 Hz in its own process; the
JSON key ``tui_vehicle`` says which ("real-50hz" / "sil-50hz").  Either way the vehicle's CPU is not
counted; the station app runs headless in the measuring process via ``App.run_test`` with its real
``LinkClient``.  Measured over ``budget_s`` (capped at 60 s, set-up included):

- ``tui_telemetry_age_ms_p99``: at every redraw, wall clock now minus the vehicle stamp of the
  control sample on screen (same host clock), 99th percentile, ms;
- ``tui_redraw_hz``: redraws per second of the timer-driven redraw (the DOF numbers; the plots
  at ``plot_hz``, measured as ``tui_plot_hz``; the thrusters table rebuilt at ``table_hz`` when its
  text changed, ``tui_table_hz``);
- ``tui_cpu_fraction``: the measuring process's CPU time (UI thread, link thread, Zenoh threads)
  over wall time; 1.0 = one core.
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
from drivers.link.loopback import free_port, unique_vehicle_id

ROOT = Path(__file__).resolve().parents[1]


def _p99(xs: list[float]) -> float:
    if not xs:
        return float("nan")
    s = sorted(xs)
    return s[min(len(s) - 1, int(round(0.99 * (len(s) - 1))))]


async def _measure(vid: str, endpoint: str, seconds: float, warmup_budget_s: float = 15.0,
                   deadline: float | None = None) -> dict[str, Any]:
    """Measure for ``seconds`` after link-up and 1 s warm-up, ending by monotonic ``deadline`` if given."""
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
            if time.monotonic() - t0 > min(15.0, warmup_budget_s):
                raise RuntimeError("perf tui: the vehicle's telemetry never arrived")
            await pilot.pause(0.05)
        await pilot.pause(1.0)  # warm-up
        if deadline is not None:
            seconds = max(3.0, min(seconds, deadline - time.monotonic()))
        ages.clear()
        plots = app.query("BraillePlot")
        table = app.query_one("ThrustersTable")
        p0, tb0 = sum(p.renders for p in plots), table.renders
        r0, c0, w0 = app.redraws, time.process_time(), time.monotonic()
        await pilot.pause(seconds)
        r1, c1, w1 = app.redraws, time.process_time(), time.monotonic()
        p1, tb1 = sum(p.renders for p in plots), table.renders
        received = app.client.received if app.client is not None else 0
    wall = w1 - w0
    return {
        "tui_telemetry_age_ms_p99": _p99(ages),
        "tui_redraw_hz": (r1 - r0) / wall,
        "tui_cpu_fraction": (c1 - c0) / wall,
        "tui_plot_hz": (p1 - p0) / max(1, len(plots)) / wall,
        "tui_table_hz": (tb1 - tb0) / wall,
        "tui_measured_s": wall,
        "tui_telemetry_samples": received,
    }


def _run_sil(budget_s: float) -> dict[str, Any]:
    """The real vehicle software in the loop (world in its process, no bus) at a 20 ms loop and
    50 Hz telemetry, in a child process (its CPU is not this process's)."""
    vid = unique_vehicle_id("perf-tui")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = subprocess.Popen(_snorkel_hil() + ["sil", "--vehicle-id", vid, "--link-listen", endpoint,
                                              "--control-period", "0.02", "--telemetry-hz", "50"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline() if proc.stdout else ""
        if not line.startswith("sil vehicle"):
            err = proc.stderr.read() if proc.stderr and proc.poll() is not None else ""
            raise RuntimeError(f"perf tui: the SIL vehicle did not start (exit {proc.poll()}): {err[-500:]}")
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
    out["tui_vehicle"] = "sil-50hz"
    return out


def _snorkel_hil() -> list[str]:
    """The `snorkel-hil` command next to this interpreter (a program, not a module of another layer)."""
    import shutil

    exe = Path(sys.executable).parent / "snorkel-hil"
    found = str(exe) if exe.exists() else shutil.which("snorkel-hil")
    if not found:
        raise RuntimeError("perf tui: the snorkel-hil command is not installed next to this Python")
    return [found]


def _run_real(budget_s: float) -> dict[str, Any]:
    """In a private namespace already: world + vehicle processes at a 20 ms loop, 50 Hz telemetry."""
    import threading

    from hil.runner import Bench
    from hil.transport.bus_run import run_over_bus
    from station.bench_tui import stop_processes

    t_start = time.monotonic()
    vid = unique_vehicle_id("perf-tui")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    bench = Bench.load("sine-yaw-demo", None, None, None)   # 60 s: longer than any budget
    period = ["--control-period", "0.02"]
    procs: list = []
    res: dict = {}

    def go() -> None:
        try:
            res["run"] = run_over_bus(bench, "realtime", "udp", keep=procs, extra_world=period,
                                      extra_vehicle=period + ["--vehicle-id", vid, "--link-listen", endpoint,
                                                              "--telemetry-hz", "50"])
        except BaseException as err:  # noqa: BLE001 - stopped on purpose; the exit codes are not ours to judge
            res["error"] = err

    runner = threading.Thread(target=go, daemon=True)
    runner.start()
    try:
        # teardown (SIGTERM, the app's exit) takes ~2 s: end the measurement 4 s before the budget
        out = asyncio.run(_measure(vid, endpoint, budget_s, warmup_budget_s=budget_s,
                                   deadline=t_start + budget_s - 4.0))
    finally:
        stop_processes(procs, runner)
    out["tui_telemetry_rate_hz"] = 50.0
    out["tui_vehicle"] = "real-50hz"
    return out


def _real_possible() -> bool:
    import shutil

    from drivers import netns

    return netns.in_private_netns() or (os.geteuid() == 0 and shutil.which("unshare") is not None
                                        and shutil.which("ip") is not None)


def run(budget_s: float = 60.0) -> dict[str, Any]:
    """Run the suite within ``budget_s`` seconds (at most 60) and return its JSON keys."""
    import json

    from drivers import netns

    budget_s = min(60.0, budget_s)
    if os.environ.get("SNORKEL_PERF_TUI_SIL") or not _real_possible():
        return _run_sil(budget_s)
    if netns.in_private_netns():
        return _run_real(budget_s)
    t0 = time.monotonic()
    cmd = netns.private_netns_command([sys.executable, "-m", "station.perf_tui", "--real", str(budget_s - 2.0)])
    env = dict(os.environ, **{netns.ENV_MARK: "1"},
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=budget_s + 30)
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
    if r.returncode != 0 or not line:
        out = _run_sil(max(10.0, budget_s - (time.monotonic() - t0)))
        out["tui_real_vehicle_error"] = (r.stderr.strip().splitlines() or [f"exit {r.returncode}"])[-1]
        return out
    return json.loads(line[-1])


if __name__ == "__main__":  # pragma: no cover
    import json

    if sys.argv[1:2] == ["--real"]:   # the child under `unshare --net` (see run)
        print(json.dumps(_run_real(float(sys.argv[2]))), flush=True)
    else:
        print(json.dumps(run(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0), indent=2))
