"""`snorkel-hil bench`: world, vehicle, tether (and station TUI or a headless recorder) locally.

Headless (`--headless`, what CI and scripts use): the vehicle starts armed on the scenario (AFSM on
the scenario's test DOF, PI on the others, unless --controller says otherwise), the
link failsafe is off, the run is recorded to logs/<UTC start>-<scenario>.mcap (hil/run_log.py:
telemetry through the tether, the world's truth on its bench-only key, the vehicle's CAN frames,
run metadata and config files), and the metrics are printed at the end (`--json`: the
`run --json` object plus `processes`, `log`, `recorded`). With the TUI the vehicle starts
disarmed and waits for the operator. A log that cannot be written is reported on stderr
(exit 1 at the end); the bench goes on controlling the vehicle.

The link is secured by default (docs/link.md "Security"): TLS endpoints, usrpwd, and the vehicle's
default-deny ACL; keys, certificate and passwords come from --secrets (default secrets/, git-ignored,
generated on first run). The TUI and the recorder are the station user (through the tether), the
world the world user; `--insecure` runs plain TCP without authentication.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
from pathlib import Path

from hil.commands.common import rate_hz_arg, seed_arg


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--bus", choices=("auto", "vcan", "udp"), default="auto")
    p.add_argument("--transport", choices=("realtime", "lockstep"), default="realtime")
    p.add_argument("--scenario", default="paper-5.1-square", metavar="SCENARIO")
    p.add_argument("--controller", default=None)
    p.add_argument("--seed", type=seed_arg, default=None, help="random seed, an integer >= 0")
    p.add_argument("--plant", default=None)
    p.add_argument("--headless", action="store_true")
    p.add_argument("--json", action="store_true")
    p.add_argument("--log", default=None, metavar="PATH", help="MCAP path (default logs/<UTC>-<scenario>.mcap)")
    p.add_argument("--telemetry-hz", type=rate_hz_arg, default=10.0)
    p.add_argument("--vehicle-id", default=None, help="link vehicle id (default: a unique bench-... id)")
    p.add_argument(
        "--tether-listen",
        default=None,
        metavar="ENDPOINT",
        help="the tether's listen endpoint, where stations and viewers connect (default: a free port; "
        "tls/... unless --insecure)",
    )
    p.add_argument(
        "--secrets",
        default=None,
        metavar="DIR",
        help="bench secrets folder (default secrets/ at the repo root, created on first run)",
    )
    p.add_argument(
        "--insecure",
        action="store_true",
        help="plain TCP link, no TLS, no passwords, no ACL (default: TLS + usrpwd + ACL)",
    )


def run(args: argparse.Namespace) -> int:
    from drivers import netns
    from drivers.bus import resolve_kind
    from drivers.link.loopback import unique_vehicle_id
    from hil.bench_run import RecordedBusRun, run_station_process
    from hil.commands.common import load_bench, metrics_table
    from hil.errors import UsageError
    from hil.runner import result_json

    # the command line first (usage errors, exit 2), before any process, namespace or secret
    if args.insecure and args.secrets:
        raise UsageError("--secrets and --insecure: expected one of them, but got both")
    if args.tether_listen and not args.insecure and not args.tether_listen.startswith("tls/"):
        raise UsageError(
            f"--tether-listen: expected a tls/... endpoint (the link is TLS unless --insecure), "
            f"but got {args.tether_listen!r}"
        )
    if not args.telemetry_hz > 0:
        raise UsageError(f"--telemetry-hz: expected a rate > 0 Hz, but got {args.telemetry_hz:g}")
    bench = load_bench(args)
    kind = resolve_kind(args.bus)
    if kind == "udp":
        netns.enter_private_netns_or_reexec(sys.argv[1:])
    secrets = None
    if not args.insecure:
        from drivers.link.security import ensure_bench_secrets

        secrets = ensure_bench_secrets(Path(args.secrets).resolve() if args.secrets else None)
    if args.headless and args.controller is None:
        # the paper's subject: AFSM on the DOF under test (the others hold with PI); `paper` compares all four
        bench.controllers = {**bench.controllers, bench.scenario.test_dof: "afsm"}
    vid = args.vehicle_id or unique_vehicle_id("bench")
    log = (
        Path(args.log)
        if args.log
        else Path("logs") / (dt.datetime.now(dt.UTC).strftime("%Y%m%dT%H%M%SZ") + f"-{bench.scenario.name}.mcap")
    )
    try:
        log.parent.mkdir(parents=True, exist_ok=True)
    except OSError:
        pass  # the recorder reports the folder (and the run goes on without a log)
    rb = RecordedBusRun(
        bench,
        args.transport,
        kind,
        log,
        vehicle_id=vid,
        tether_listen=args.tether_listen,
        headless=args.headless,
        telemetry_hz=args.telemetry_hz,
        secrets=secrets,
    )
    during = None
    if not args.headless:

        def during(procs, runner) -> None:
            # the TUI (issue 5): `snorkel-hil station` as a process on this terminal; however it ends,
            # world and vehicle are stopped (hil/bench_run.py); every command the operator sends and its
            # reply go into the run's log too (the station writes them to a part joined at the end)
            run_station_process(
                vid,
                rb.tether_ep,
                procs,
                runner,
                log_dir=log.parent,
                secrets_folder=None if secrets is None else secrets.folder,
                run_log=rb.station_log if rb.recording else None,
            )

    record, info = rb.run(during)
    log_ok = rb.log_ok
    if record is None:
        return 0 if log_ok else 1
    out = result_json(bench, record, info)
    tether = rb.tether
    recorder = rb.recorder  # the station's recorder, `snorkel-hil record`, a process of its own
    out["processes"] = (
        info["processes"]
        + [{"name": "tether", "pid": tether.pid, "exit_code": tether.returncode}]
        + (
            [{"name": "recorder", "pid": recorder.pid, "exit_code": recorder.returncode}]
            if recorder is not None
            else []
        )
    )
    out["log"] = str(log) if rb.recording else None
    out["recorded"] = dict(rb.counts)
    # the control steps that ran (an operator may quit before the scenario's end): the metrics
    # above are over these, not over the scenario's full length
    out["steps_run"] = len(record.arrays()[0])
    out["sim_s"] = out["steps_run"] * bench.ctrl.control_period_s
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(
            metrics_table(out) + f"\nlog: {out['log']}\n"
            f"{out['steps_run']} of {bench.n_steps} control steps ran; the run began with "
            f"{bench.scenario.test_dof} on {bench.controllers[bench.scenario.test_dof]} (operator switches are in the "
            "log); the paper's comparison "
            "(PI / SM / AFSM / AFSM-AW on each Section 5 experiment): snorkel-hil paper  "
            "(this run in Rerun: snorkel-hil review " + str(out["log"]) + ")"
        )
    return 0 if log_ok else 1
