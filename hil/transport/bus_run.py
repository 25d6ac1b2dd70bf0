"""`run --transport lockstep|realtime`: start `snorkel-hil world` and `snorkel-hil vehicle` as OS
processes on one bus, wait for them, join their records and compute the same metrics."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from drivers import netns
from drivers.bus import free_udp_port, resolve_kind
from hil.errors import SnorkelError

#: Seconds world and vehicle have, together, to end on SIGTERM (they write their records) before SIGKILL.
STOP_GRACE_S = 5.0


def snorkel_command() -> list[str]:
    """The `snorkel-hil` entry point next to this interpreter (so `ps` shows the command)."""
    exe = Path(sys.executable).parent / "snorkel-hil"
    if exe.exists():
        return [str(exe)]
    found = shutil.which("snorkel-hil")
    return [found] if found else [sys.executable, "-m", "drivers.cli"]


#: How the children start: "exec" a fresh `snorkel-hil SIDE ...` process, or "fork" this one
#: after loading what they need once (hil/transport/fork_launch.py: single-threaded parents only).
LAUNCHES = ("exec", "fork")


def _start(args: list[str], tmp: Path, name: str, launch: str = "exec"):
    """Start `snorkel-hil ARGS` (a Popen, or a ForkedChild with the same interface), its stderr in
    ``tmp/<name>.stderr`` (a pipe nobody reads while the parent waits would fill and block it)."""
    if launch == "fork":
        from hil.transport.fork_launch import ForkedChild

        return ForkedChild(args, tmp / f"{name}.stderr")
    with open(tmp / f"{name}.stderr", "w") as err:
        return subprocess.Popen(snorkel_command() + args, stdout=subprocess.DEVNULL, stderr=err)


def _last_line(tmp: Path, name: str) -> str:
    try:
        lines = (tmp / f"{name}.stderr").read_text(errors="replace").strip().splitlines()
    except OSError:
        return ""
    return lines[-1] if lines else ""


#: How often the parent looks at its children while they run (s).
POLL_S = 0.05


def _wait_all(procs: dict[str, subprocess.Popen], limit_s: float, end_on_failure: bool = True) -> list[str]:
    """Wait until every child has ended, or (``end_on_failure``) one has failed, or ``limit_s`` has
    passed (then all are killed); returns the children that failed, in the order they did.  A
    child that fails ends the run at once: its peer would otherwise wait (lockstep) or step on its
    own timer (real time, up to 1.5 x the scenario) for nothing, and the cause would be reported
    only then."""
    deadline = time.monotonic() + limit_s
    failed: list[str] = []
    while True:
        for side, p in procs.items():
            if side not in failed and p.poll() not in (None, 0):
                failed.append(side)
        if (failed and end_on_failure) or all(p.poll() is not None for p in procs.values()):
            return failed
        if time.monotonic() > deadline:
            for side, p in procs.items():
                if p.poll() is None:
                    p.kill()
                    p.wait()
                    failed.append(side)
            return failed
        time.sleep(POLL_S)


def bench_args(bench) -> list[str]:
    sc = bench.scenario
    args = [str(bench.scenario_path) if bench.scenario_path else sc.name]
    args += ["--controller", ",".join(f"{d}={c}" for d, c in bench.controllers.items()), "--seed", str(bench.seed)]
    args += ["--plant", bench.plant_ref] if bench.plant_ref else []
    return args


def run_over_bus(
    bench,
    transport: str,
    bus: str = "auto",
    argv: list[str] | None = None,
    timeout_s: float = 5.0,
    extra_world: list[str] | None = None,
    keep: list | None = None,
    extra_vehicle: list[str] | None = None,
    child_args: list[str] | None = None,
    external_nodes: list[str] | tuple[str, ...] = (),
    end_on_failure: bool = True,
    launch: str = "exec",
):
    """Returns (RunRecord, info) like run_inproc. For a udp bus the calling process must be in a
    private network namespace; the CLI re-executes itself into one first.

    `bench` may also be a zero-argument callable returning the Bench, with `child_args` the
    scenario/controller/seed/plant arguments of the two processes: then they are started first and
    the bench is loaded while they start up (`run` does this: ~0.3 s less wall); info["bench"] is it.
    `external_nodes`: these sensor boards run as `snorkel-hil node NAME` processes of their own
    (hil/transport/external_nodes.py), started before the world.  `end_on_failure`: a child that
    fails ends the run and the others are stopped (`run`, a soak); False on a bench whose operator
    may restart a crashed vehicle while the world runs on (hil/bench_run.py restart_process).
    `launch`: one of LAUNCHES; "fork" loads what the children need here first, inside the
    start-up phase (phases_s["start_s"])."""
    if launch not in LAUNCHES:
        raise ValueError(f"launch {launch!r}: expected one of {LAUNCHES}")
    kind = resolve_kind(bus)
    if kind == "udp" and not netns.in_private_netns():
        if argv is not None:
            netns.enter_private_netns_or_reexec(argv)
        raise SnorkelError(
            "udp bus outside a private network namespace: run as root via the CLI "
            "(it re-executes into `unshare --net`), or use vcan"
        )
    t0 = time.perf_counter()
    t0_unix_s = time.time()
    port = free_udp_port() if kind == "udp" else None
    tmp = Path(tempfile.mkdtemp(prefix="snorkel-run-"))
    base = child_args if child_args is not None else bench_args(bench)
    common = base + ["--bus", kind, "--clock", transport, "--timeout", str(timeout_s)]
    if port:
        common += ["--port", str(port)]
    if external_nodes:
        bench_port = str(free_udp_port())
        extra_world = (extra_world or []) + ["--external-nodes", ",".join(external_nodes), "--bench-port", bench_port]
    procs = {}
    try:
        if launch == "fork":
            from hil.transport.fork_launch import preload_children

            preload_children()
        for n in external_nodes:
            procs[f"node-{n}"] = _start(
                ["node", n]
                + base
                + ["--bus", kind]
                + (["--port", str(port)] if port else [])
                + ["--bench-port", bench_port, "--stats", str(tmp / f"node-{n}.json")],
                tmp,
                f"node-{n}",
                launch,
            )
        for side in ("vehicle", "world"):
            extra = (extra_world or []) if side == "world" else (extra_vehicle or [])
            procs[side] = _start(
                [side] + common + extra + ["--record", str(tmp / f"{side}.npz"), "--stats", str(tmp / f"{side}.json")],
                tmp,
                side,
                launch,
            )
        if keep is not None:
            keep.extend(procs.values())
        if callable(bench):
            bench = bench()
        limit = bench.scenario.duration_s * (1.5 if transport == "realtime" else 1.0) + 60
        failed = _wait_all(procs, limit, end_on_failure)
        if failed:
            running = sorted(s for s, p in procs.items() if p.poll() is None)  # stopped by the finally below
            raise SnorkelError(
                "bus run failed: "
                + "; ".join(f"{s} exited {procs[s].returncode}: {_last_line(tmp, s)}" for s in failed)
                + (f" (stopping the others: {', '.join(running)})" if running else "")
            )
        record = bench.make_record()
        record.load_half(tmp / "world.npz", "truth")
        record.load_half(tmp / "vehicle.npz", "control")
        stats = {s: json.loads((tmp / f"{s}.json").read_text()) for s in procs}
    finally:
        # every child told at once, then STOP_GRACE_S for all of them together (not one after another)
        live = [p for p in procs.values() if p.poll() is None]
        for p in live:
            p.terminate()
        deadline = time.monotonic() + STOP_GRACE_S
        for p in live:
            try:
                p.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        shutil.rmtree(tmp, ignore_errors=True)
    wall = time.perf_counter() - t0
    w = stats.get("world", {})
    phases = {}
    if "first_sync_unix_s" in w:  # start-up (both processes up to the first SYNC), stepping, the rest
        phases = {"start_s": w["first_sync_unix_s"] - t0_unix_s, "steps_s": w["end_unix_s"] - w["first_sync_unix_s"]}
        phases["end_s"] = wall - phases["start_s"] - phases["steps_s"]
    info = {
        "transport": f"{transport}-{kind}",
        "wall_s": wall,
        "phases_s": phases,
        "bus_frames": sum(st["sent"] for st in stats.values()),
        "timing": stats.get("vehicle", {}).get("timing", {}),
        "stats": stats,
        "processes": [{"name": s, "pid": p.pid, "exit_code": p.returncode} for s, p in procs.items()],
    }
    if child_args is not None:
        info["bench"] = bench
    return record, info
