"""A recorded bus run: world, vehicle, tether and the station's recorder as processes.

Bench orchestration, apart from what goes into a log (hil/run_log.py).  Every process is the same
program re-executed (`snorkel-hil world|vehicle|tether|record|station ...`, hil.transport.bus_run
.snorkel_command): hil never imports the station, it starts it.

- :class:`RecordedBusRun`: the tether, then the recorder (`snorkel-hil record`, when there is a
  log), then world and vehicle (hil.transport.bus_run.run_over_bus, in a thread); ``during(procs,
  runner)`` runs while they do.  When the run ends the recorder gets the ``run_end`` metadata and
  closes the log; the vehicle's CAN frames (``<stem>.can.mcap``, written by the vehicle process)
  and the operator's commands (``<stem>.station.mcap``, written by the TUI's station process) are
  joined into the log with drivers.logread.merge.
- :func:`run_station_process`: the bench's TUI, `snorkel-hil station` on this terminal, and however
  it ends, world and vehicle stopped (:func:`stop_processes`).

``stop_processes`` is careful about the one race that leaked processes: an operator who quits
before the bus run has started both processes (``procs`` still empty) would otherwise leave them
running the whole scenario.  It waits (a bounded time) for the runner to publish them, sends
SIGTERM, waits, then SIGKILLs any that did not go.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from hil.errors import LogError
from hil.run_log import attach_paths, can_log_path, run_end, run_metadata

#: The bus run starts exactly these two processes (hil.transport.bus_run.run_over_bus).
BUS_PROCESSES = 2


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def stop_process(proc: subprocess.Popen, grace_s: float = 5.0) -> None:
    """SIGTERM ``proc``, wait up to ``grace_s``, then SIGKILL."""
    if proc.poll() is None:
        proc.terminate()
    try:
        proc.wait(grace_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def stop_processes(
    procs: list[Any],
    runner: threading.Thread | None,
    *,
    expected: int = BUS_PROCESSES,
    start_wait_s: float = 15.0,
    grace_s: float = 5.0,
) -> None:
    """Terminate every process in ``procs`` (the list the runner fills), then join ``runner``."""
    deadline = time.monotonic() + start_wait_s
    while len(procs) < expected and runner is not None and runner.is_alive() and time.monotonic() < deadline:
        time.sleep(0.02)
    for p in list(procs):
        if p.poll() is None:
            p.terminate()
    end = time.monotonic() + grace_s
    for p in list(procs):
        try:
            p.wait(max(0.1, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    if runner is not None:
        runner.join(grace_s)


def bench_process(procs: list[Any], name: str) -> subprocess.Popen | None:
    """The bench's `snorkel-hil NAME ...` process (``world``, ``vehicle``, ``node``) in ``procs``, the
    list the runner fills (the newest one when it was restarted)."""
    from hil.transport.bus_run import snorkel_command

    at = len(snorkel_command())
    found = [p for p in procs if isinstance(p.args, list) and len(p.args) > at and p.args[at] == name]
    return found[-1] if found else None


def restart_process(procs: list[Any], name: str, outputs: Path, stderr: Path | None = None) -> subprocess.Popen:
    """Start the bench's ``name`` process again with its own command line, as an operator restarts a
    crashed program; the new one goes into ``procs`` (so stop_processes ends it too).  Its record and
    stats (``--record``, ``--stats``) go to ``outputs`` (the runner's temporary folder ends with the
    run it started, which a crash has ended), its stderr to ``stderr`` (default: discarded; nobody
    reads a pipe of it).  The old process must have ended."""
    old = bench_process(procs, name)
    if old is None:
        raise LookupError(f"no {name} process in this bench run")
    if old.poll() is None:
        raise RuntimeError(f"the {name} process (pid {old.pid}) is still running; it is restarted after it ended")
    n = sum(1 for p in procs if bench_process([p], name) is p)  # restarts so far + 1
    args = list(old.args)
    for opt, suffix in (("--record", "npz"), ("--stats", "json")):
        if opt in args:
            args[args.index(opt) + 1] = str(Path(outputs) / f"{name}-restart{n}.{suffix}")
    err = open(stderr, "w") if stderr is not None else subprocess.DEVNULL  # noqa: SIM115 - the child owns it
    try:
        new = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=err)
    finally:
        if stderr is not None:
            err.close()  # type: ignore[union-attr]
    procs.append(new)
    return new


def station_log_path(log: str | os.PathLike[str]) -> Path:
    """Where the TUI's station process writes the operator's commands and replies of a run."""
    p = Path(log)
    return p.with_name(p.stem + ".station.mcap")


def run_station_process(
    vehicle_id: str,
    tether_ep: str,
    procs: list[Any],
    runner: threading.Thread | None,
    *,
    log_dir: str | Path = "logs",
    secrets_folder: str | Path | None = None,
    run_log: str | Path | None = None,
) -> int:
    """`snorkel-hil station` on this terminal until the operator quits; then stop the bench's processes.
    Returns the station's exit code."""
    from hil.transport.bus_run import snorkel_command

    cmd = snorkel_command() + ["station", "--vehicle", vehicle_id, "--connect", tether_ep, "--log-dir", str(log_dir)]
    if secrets_folder is not None:
        cmd += ["--secrets", str(secrets_folder)]
    if run_log is not None:
        cmd += ["--run-log", str(run_log)]
    station = None
    try:
        station = subprocess.Popen(cmd)  # this terminal: stdin, stdout and stderr inherited
        return station.wait()
    finally:
        if station is not None and station.poll() is None:
            stop_process(station)
        stop_processes(procs, runner)


class RecordedBusRun:
    """World, vehicle and tether as processes (hil.transport.bus_run), recorded to ``log``.

    ``during(procs, runner)`` runs while the bus run goes on (default: wait for it).
    Returns (record, info) from :meth:`run`; ``self.counts`` has the recorded messages per kind and
    ``self.log_ok`` says whether the log holds the whole run.
    """

    def __init__(
        self,
        bench: Any,
        transport: str,
        kind: str,
        log: str | os.PathLike[str] | None,
        *,
        vehicle_id: str | None = None,
        tether_listen: str | None = None,
        headless: bool = True,
        telemetry_hz: float | None = None,
        extra_vehicle: Iterable[str] = (),
        secrets: Any = None,
        extra_tether: Iterable[str] = (),
        end_on_failure: bool = False,
    ) -> None:
        """``end_on_failure``: a world or vehicle that fails ends the run (a soak); by default the
        others run on, as on a bench whose operator restarts a crashed vehicle (restart_process)."""
        from drivers.link.loopback import free_port, unique_vehicle_id

        self.bench = bench
        self.transport = transport
        self.kind = kind
        self.log = Path(log) if log else None
        self.vid = vehicle_id or unique_vehicle_id("run")
        # secrets (drivers.link.security.BenchSecrets): TLS + usrpwd + the vehicle's default-deny ACL;
        # the recorder (and the TUI) are the station user, the world the world user
        self.secrets = secrets
        link = "tls" if secrets is not None else "tcp"
        self.vehicle_ep = f"{link}/127.0.0.1:{free_port()}"
        self.tether_ep = tether_listen or f"{link}/127.0.0.1:{free_port()}"
        self.truth_ep = f"tcp/127.0.0.1:{free_port()}"  # bench-side; with secrets: usrpwd, world user only
        self.fault_ep = f"{link}/127.0.0.1:{free_port()}"  # the world's bench-side fault session (not via the tether)
        self.headless = headless
        # every control step on the link, so the log holds control and thrusters at every instant
        self.telemetry_hz = telemetry_hz or 1.0 / bench.ctrl.control_period_s
        self.extra_vehicle = list(extra_vehicle)
        self.extra_tether = list(extra_tether)  # e.g. ["--control", PORT]: a test cuts the tether
        self.end_on_failure = end_on_failure
        self._runner: threading.Thread | None = None  # the thread that runs world and vehicle (run())
        self.counts: dict[str, int] = {}
        self.tether: Any = None
        self.recorder: subprocess.Popen | None = None  # `snorkel-hil record`, while the log is being written
        self.recording = False  # the recorder opened the log
        self._early = ""  # a line the recorder wrote before its report
        self.log_ok = False
        self.procs: list = []

    @property
    def station_log(self) -> Path | None:
        """Where a TUI of this run writes the operator's commands (joined into the log at the end)."""
        return station_log_path(self.log) if self.log is not None else None

    def _start_recorder(self) -> bool:
        """Start `snorkel-hil record` on the log; True once it records (False: the run goes on without)."""
        from hil.transport.bus_run import snorkel_command

        assert self.log is not None
        cmd = snorkel_command() + [
            "record",
            "--vehicle",
            self.vid,
            "--connect",
            self.tether_ep,
            "--listen",
            self.truth_ep,
            "--out",
            str(self.log),
        ]
        if self.secrets is not None:
            cmd += ["--secrets", str(self.secrets.folder)]
        self.recorder = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        meta = run_metadata(self.bench, f"{self.transport}-{self.kind}", self.vid)
        first = {"metadata": meta, "attachments": attach_paths(self.bench)}
        assert self.recorder.stdin is not None and self.recorder.stdout is not None
        self.recorder.stdin.write(json.dumps(first) + "\n")
        self.recorder.stdin.flush()
        line = self.recorder.stdout.readline()  # "recording LOG", or its final report when it could not
        self.recording = line.startswith("recording ")
        if not self.recording:
            self._finish_recorder(None, first_line=line)
        return self.recording

    def _finish_recorder(self, end: dict[str, str] | None, first_line: str = "") -> None:
        """Give the recorder the run's end (``run_end``), end its stdin, read its report, wait for it."""
        rec = self.recorder
        if rec is None:
            return
        assert rec.stdin is not None and rec.stdout is not None
        try:
            if end is not None:
                rec.stdin.write(json.dumps({"metadata": {"run_end": end}}) + "\n")
            rec.stdin.close()
        except (BrokenPipeError, OSError):
            pass  # it ended already (its error is on stderr)
        report: dict[str, Any] = {}
        for line in [first_line, *rec.stdout]:
            if line.startswith("{"):
                report = json.loads(line)
        try:
            code = rec.wait(30)
        except subprocess.TimeoutExpired:
            stop_process(rec)
            code = rec.returncode
        self.counts = dict(report.get("counts", {}))
        self.log_ok = self.recording and code == 0 and report.get("error") is None

    def run(self, during: Callable[[list, threading.Thread], None] | None = None) -> tuple[Any, dict]:
        from hil.transport.bus_run import run_over_bus, snorkel_command

        bench = self.bench
        self.tether = subprocess.Popen(
            snorkel_command()
            + ["tether", "--listen", self.tether_ep, "--forward", self.vehicle_ep, *self.extra_tether],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        extra = [
            "--vehicle-id",
            self.vid,
            "--link-listen",
            f"{self.vehicle_ep},{self.fault_ep}",
            "--telemetry-hz",
            repr(self.telemetry_hz),
        ] + self.extra_vehicle
        if not self.headless:
            extra.append("--station")
        extra_world: list[str] = ["--vehicle-id", self.vid, "--fault-connect", self.fault_ep]  # operator faults
        if self.secrets is not None:
            extra += ["--secrets", str(self.secrets.folder)]
            extra_world += ["--secrets", str(self.secrets.folder)]
        result: dict = {}
        can_log = None
        try:
            if self.log is not None and self._start_recorder():
                can_log = can_log_path(self.log)
                extra += ["--can-log", str(can_log)]
                extra_world += ["--link-connect", self.truth_ep, "--link-wait-s", "20"]

            def bus() -> None:
                try:
                    result["run"] = run_over_bus(
                        bench,
                        self.transport,
                        self.kind,
                        extra_vehicle=extra,
                        extra_world=extra_world,
                        keep=self.procs,
                        end_on_failure=self.end_on_failure,
                    )
                except BaseException as err:  # noqa: BLE001 - re-raised below
                    result["error"] = err

            runner = threading.Thread(target=bus, name="bench-bus")
            runner.start()
            self._runner = runner
            if self.recording:
                # the recorder says "truth" once the vehicle is present and the truth subscribed (the
                # world starts stepping then): what runs during the run starts on a vehicle that is up
                self._early = self.recorder.stdout.readline()
            if during is None:
                runner.join()
            else:
                during(self.procs, runner)
        finally:
            self.stop_bus()
            if self.recording:
                end = None
                if "run" in result:
                    rec, info = result["run"]
                    end = run_end(info, len(rec.control_cols.get("t", [])))
                self._finish_recorder(end, first_line=self._early)
            stop_process(self.tether)
        if "error" in result:
            raise result["error"]
        if self.recording and self.log is not None:
            parts = [p for p in (can_log, self.station_log) if p is not None]
            if self.log_ok:
                for part in parts:
                    self._join(part)
            else:
                for part in parts:
                    if part.exists():
                        _say(f"note: {part} is not joined into {self.log} (the log is incomplete)")
        return result.get("run", (None, None))

    def stop_bus(self) -> None:
        """If world and vehicle still run, stop them and wait for the bus thread: for leaving run()
        early (Ctrl-C, SIGTERM, an error in ``during``, which calls it before it waits for the
        thread). Without it a SIGTERM of a soak left its process waiting for that thread for as
        long as the scenario."""
        from hil.transport.bus_run import STOP_GRACE_S

        runner = self._runner
        if runner is None or not runner.is_alive():
            return
        for p in self.procs:
            if p.poll() is None:
                p.terminate()
        runner.join(STOP_GRACE_S + 5.0)

    def station_security(self) -> Any:
        """The LinkSecurity of a station session of this run (the TUI's), None without secrets."""
        return None if self.secrets is None else self.secrets.for_role("station")

    def _join(self, part: Path) -> None:
        """Join a part written by another process (the vehicle's CAN frames, the station's commands) into the log."""
        from drivers import logread

        assert self.log is not None
        if not part.exists():
            if part.name.endswith(".can.mcap"):
                _say(f"warning: the vehicle wrote no CAN log ({part}); {self.log} has no CAN frames")
            return
        tmp = self.log.with_name(self.log.stem + ".merging.mcap")
        try:
            inf = logread.merge(self.log, part, tmp)
            os.replace(tmp, self.log)
            part.unlink()
        except (LogError, OSError) as err:
            _say(
                f"error: joining {part.name} failed: {err}; the two parts stay: {self.log} and {part} "
                f"(join them with `snorkel-hil log merge`)"
            )
            tmp.unlink(missing_ok=True)
            return
        for c in inf.channels:
            if c.schema_name == "snorkel.CanFrame":
                self.counts["can"] = c.message_count
