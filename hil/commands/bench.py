"""`snorkel-hil bench`: world, vehicle, tether (and station TUI or a headless recorder) locally.

Headless (`--headless`, what CI and scripts use): the vehicle starts armed on the scenario, the
link failsafe is off, telemetry is recorded to logs/<UTC start>-<scenario>.mcap through the
tether, and the metrics are printed at the end (`--json`: the `run --json` object plus
`processes`). With the TUI the vehicle starts disarmed and waits for the operator.
"""
from __future__ import annotations

import argparse
import datetime as dt
import json
import subprocess
import sys
import threading
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--bus", choices=("auto", "vcan", "udp"), default="auto")
    p.add_argument("--transport", choices=("realtime", "lockstep"), default="realtime")
    p.add_argument("--scenario", default="paper-5.1-square", metavar="SCENARIO")
    p.add_argument("--controller", default=None)
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--plant", default=None)
    p.add_argument("--headless", action="store_true")
    p.add_argument("--json", action="store_true")
    p.add_argument("--log", default=None, metavar="PATH", help="MCAP path (default logs/<UTC>-<scenario>.mcap)")
    p.add_argument("--telemetry-hz", type=float, default=10.0)


def run(args: argparse.Namespace) -> int:
    from drivers import netns
    from drivers.bus import resolve_kind
    from drivers.link.config import LinkConfig, open_session
    from drivers.link.testing import free_port, unique_vehicle_id
    from hil.commands.common import metrics_table
    from hil.runner import Bench, result_json
    from hil.transport.bus_run import run_over_bus, snorkel_command

    kind = resolve_kind(args.bus)
    if kind == "udp":
        netns.enter_private_netns_or_reexec(sys.argv[1:])
    bench = Bench.load(args.scenario, args.controller, args.plant, args.seed)
    vid = unique_vehicle_id("bench")
    vehicle_ep = f"tcp/127.0.0.1:{free_port()}"
    tether_ep = f"tcp/127.0.0.1:{free_port()}"
    log = Path(args.log) if args.log else Path("logs") / (
        dt.datetime.now(dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ") + f"-{bench.scenario.name}.mcap")
    log.parent.mkdir(parents=True, exist_ok=True)
    tether = subprocess.Popen(snorkel_command() + ["tether", "--listen", tether_ep, "--forward", vehicle_ep],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    extra = ["--vehicle-id", vid, "--link-listen", vehicle_ep, "--telemetry-hz", str(args.telemetry_hz)]
    if not args.headless:
        extra.append("--station")
    procs: list = []
    result: dict = {}

    def bus() -> None:
        try:
            result["run"] = run_over_bus(bench, args.transport, kind, extra_vehicle=extra, keep=procs)
        except BaseException as err:  # noqa: BLE001 - reported below
            result["error"] = err

    runner = threading.Thread(target=bus, name="bench-bus")
    runner.start()
    session = open_session(LinkConfig("station", vid, connect=(tether_ep,)))
    recorder = None
    try:
        from station.recorder_sub import LinkRecorder

        meta = {"run": {"scenario": bench.scenario.name, "transport": args.transport, "bus": kind,
                        "seed": str(bench.seed), "plant": bench.truth.name,
                        "controllers": json.dumps(bench.controllers),
                        "adaptation_window_s": str(bench.scenario.adaptation_window_s),
                        "thrust_max_N": str(bench.thrusters.thrust_max_N)}}
        recorder = LinkRecorder(session, vid, str(log), meta)
        if args.headless:
            runner.join()
        else:
            from station.app import StationApp  # the TUI (issue 5); it declares the station's presence

            StationApp(vid, link=LinkConfig("station", vid, connect=(tether_ep,)), log_dir=str(log.parent)).run()
            for p in procs:
                if p.poll() is None:
                    p.terminate()
            runner.join(10)
    finally:
        if recorder is not None:
            recorder.close()
        session.close()
        tether.terminate()
        try:
            tether.wait(5)
        except subprocess.TimeoutExpired:
            tether.kill()
    if "error" in result:
        raise result["error"]
    if "run" not in result:
        return 0
    record, info = result["run"]
    out = result_json(bench, record, info)
    out["processes"] = info["processes"] + [{"name": "tether", "pid": tether.pid, "exit_code": tether.returncode}]
    out["log"] = str(log)
    out["recorded"] = dict(recorder.counts) if recorder else {}
    print(json.dumps(out, indent=2) if args.json else metrics_table(out) + f"\nlog: {log}")
    return 0
