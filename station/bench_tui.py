"""The TUI side of `snorkel-hil bench`: run the station app, then stop every process the bench started.

``run_station(vehicle_id, tether_ep, procs, runner, ...)`` is the bench's ``during`` hook: it opens
the ``StationApp`` on the tether's endpoint and, however the app ends (``q``, an exception, a
signal), stops the world and vehicle processes of the bus run with ``stop_processes``.  The
tether is stopped by the caller (hil.run_log.RecordedBusRun) in its ``finally``.

``stop_processes`` is careful about the one race that leaked processes: an operator who quits
before the bus run has started both processes (``procs`` still empty) would otherwise leave
them running the whole scenario.  It waits (a bounded time) for the runner to publish them,
sends SIGTERM, waits, then SIGKILLs any that did not go.
"""
from __future__ import annotations

import subprocess
import threading
import time
from pathlib import Path
from typing import Any, Callable

#: The bus run starts exactly these two processes (hil.transport.bus_run.run_over_bus).
BUS_PROCESSES = 2


def stop_processes(procs: list[Any], runner: threading.Thread | None, *, expected: int = BUS_PROCESSES,
                   start_wait_s: float = 15.0, grace_s: float = 5.0) -> None:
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


def run_station(vehicle_id: str, tether_ep: str, procs: list[Any], runner: threading.Thread | None, *,
                log_dir: str | Path = "logs", app_factory: Callable[..., Any] | None = None,
                run: Callable[[Any], Any] | None = None, security: Any = None, run_log: Any = None) -> None:
    """Open the station on ``tether_ep`` until the operator quits; then stop the bench's processes.

    ``security``: the station's LinkSecurity (TLS + usrpwd; ``RecordedBusRun.station_security()``).
    ``app_factory`` / ``run`` exist for tests (a headless ``run_test`` instead of ``App.run``).
    """
    from drivers.link.config import LinkConfig
    from station.app import StationApp

    factory = app_factory or StationApp
    try:
        link = LinkConfig("station", vehicle_id, connect=(tether_ep,), security=security)
        app = factory(vehicle_id, link=link, log_dir=str(log_dir), **({"run_log": run_log} if run_log is not None else {}))
        (run or (lambda a: a.run()))(app)
    finally:
        stop_processes(procs, runner)
