"""`snorkel-hil perf --suite tui`: does the station keep up with 50 Hz telemetry?

Beside the other benchmarks (hil/perf_*.py); the station is measured as the program it is: a
`snorkel-hil station --measure-s S` process (station/measure.py: its app headless with its real
``LinkClient``; it reports its own redraw rates, telemetry age on screen and CPU) on the endpoint
of a vehicle this module starts:

- the REAL vehicle when this machine can give it a private network namespace (root and
  ``unshare``): `snorkel-hil world` and `snorkel-hil vehicle` processes on the udp bus with
  ``--control-period 0.02 --telemetry-hz 50`` (the paper's 100 ms loop would give only 10 Hz), the
  vehicle armed (headless link: no failsafe), the station connected straight to the vehicle;
- otherwise (or with ``SNORKEL_PERF_TUI_SIL=1``) the same vehicle software in the loop
  (hil/vehicle_sil.py: the world in the vehicle's process, no bus) at 50 Hz in its own process.

The JSON key ``tui_vehicle`` says which ("real-50hz" / "sil-50hz").  The vehicle's CPU is not
counted (another process).  The whole suite takes at most ``budget_s`` (capped at 60 s), set-up
included.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from drivers.link.loopback import free_port, unique_vehicle_id

ROOT = Path(__file__).resolve().parents[1]
#: start-up of the station process (interpreter, Textual, Zenoh) and link-up, before it measures (s)
STATION_SETUP_S = 6.0


def measure_station(vid: str, endpoint: str, seconds: float, link_wait_s: float = 15.0) -> dict[str, Any]:
    """Run `snorkel-hil station --measure-s seconds` on ``endpoint``; its JSON object."""
    from hil.transport.bus_run import snorkel_command

    cmd = snorkel_command() + [
        "station",
        "--vehicle",
        vid,
        "--connect",
        endpoint,
        "--measure-s",
        repr(seconds),
        "--link-wait-s",
        repr(link_wait_s),
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=seconds + link_wait_s + 30)
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
    if r.returncode != 0 or not line:
        raise RuntimeError(
            f"perf tui: the station did not measure (exit {r.returncode}): "
            f"{(r.stderr.strip().splitlines() or ['no output'])[-1]}"
        )
    return json.loads(line[-1])


def _run_sil(budget_s: float) -> dict[str, Any]:
    """The real vehicle software in the loop (world in its process, no bus) at a 20 ms loop and
    50 Hz telemetry, in a child process."""
    from hil.bench_run import stop_process
    from hil.transport.bus_run import snorkel_command

    vid = unique_vehicle_id("perf-tui")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = subprocess.Popen(
        snorkel_command()
        + ["sil", "--vehicle-id", vid, "--link-listen", endpoint, "--control-period", "0.02", "--telemetry-hz", "50"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline() if proc.stdout else ""
        if not line.startswith("sil vehicle"):
            err = proc.stderr.read() if proc.stderr and proc.poll() is not None else ""
            raise RuntimeError(f"perf tui: the SIL vehicle did not start (exit {proc.poll()}): {err[-500:]}")
        out = measure_station(vid, endpoint, max(3.0, budget_s - 8.0 - STATION_SETUP_S))
    finally:
        stop_process(proc)
    out["tui_vehicle"] = "sil-50hz"
    return out


def _run_real(budget_s: float) -> dict[str, Any]:
    """In a private namespace already: world + vehicle processes at a 20 ms loop, 50 Hz telemetry."""
    import threading

    from hil.bench_run import stop_processes
    from hil.runner import Bench
    from hil.transport.bus_run import run_over_bus

    t_start = time.monotonic()
    vid = unique_vehicle_id("perf-tui")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    bench = Bench.load("sine-yaw-demo", None, None, None)  # 60 s: longer than any budget
    period = ["--control-period", "0.02"]
    procs: list = []
    res: dict = {}

    def go() -> None:
        try:
            res["run"] = run_over_bus(
                bench,
                "realtime",
                "udp",
                keep=procs,
                extra_world=period,
                extra_vehicle=period + ["--vehicle-id", vid, "--link-listen", endpoint, "--telemetry-hz", "50"],
            )
        except BaseException as err:  # noqa: BLE001 - stopped on purpose; the exit codes are not ours to judge
            res["error"] = err

    runner = threading.Thread(target=go, daemon=True)
    runner.start()
    try:
        # teardown (SIGTERM of world and vehicle) takes ~2 s: end the measurement 4 s before the budget
        left = budget_s - 4.0 - (time.monotonic() - t_start)
        out = measure_station(vid, endpoint, max(3.0, left - STATION_SETUP_S - 8.0), link_wait_s=max(10.0, left / 3))
    finally:
        stop_processes(procs, runner)
    out["tui_vehicle"] = "real-50hz"
    return out


def _real_possible() -> bool:
    import shutil

    from drivers import netns

    return netns.in_private_netns() or (
        os.geteuid() == 0 and shutil.which("unshare") is not None and shutil.which("ip") is not None
    )


def run(budget_s: float = 60.0) -> dict[str, Any]:
    """Run the suite within ``budget_s`` seconds (at most 60) and return its JSON keys."""
    from drivers import netns

    budget_s = min(60.0, budget_s)
    if os.environ.get("SNORKEL_PERF_TUI_SIL") or not _real_possible():
        return _run_sil(budget_s)
    if netns.in_private_netns():
        return _run_real(budget_s)
    t0 = time.monotonic()
    cmd = netns.private_netns_command([sys.executable, "-m", "hil.perf_tui", "--real", str(budget_s - 2.0)])
    env = dict(
        os.environ, **{netns.ENV_MARK: "1"}, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")
    )
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=budget_s + 30)
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
    if r.returncode != 0 or not line:
        out = _run_sil(max(10.0, budget_s - (time.monotonic() - t0)))
        out["tui_real_vehicle_error"] = (r.stderr.strip().splitlines() or [f"exit {r.returncode}"])[-1]
        return out
    return json.loads(line[-1])


if __name__ == "__main__":  # pragma: no cover
    if sys.argv[1:2] == ["--real"]:  # the child under `unshare --net` (see run)
        print(json.dumps(_run_real(float(sys.argv[2]))), flush=True)
    else:
        print(json.dumps(run(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0), indent=2))
