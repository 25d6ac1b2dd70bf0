"""Suite-wide set-up: which tests are real-time tests, and which run in this process only.

`make test` runs the suite in two passes (Makefile), with two pytest processes of their own beside them:
1. pass 1: what is neither real-time nor in-process on two pytest-xdist workers, one per core:
   lockstep HIL runs, campaigns on Dask, CLI runs, whose results do not depend on timing and
   which keep a core busy;
2. pass 2: the real-time tests (assertions on the wall clock: real-time transport, failsafe and
   LINK LOST timing, the operator's pty session, benchmarks run as smoke tests), a file per worker
   (``--dist loadfile``), never beside a CPU-bound test of pass 1.  They wait on the wall clock
   most of the time, so three files at once share two cores without starving each other.
A file is a real-time test by being listed here or by ``pytestmark = pytest.mark.realtime``.
The in-process tests (INPROCESS_FILES, marker ``inprocess``: no process, no socket, no wall
clock) run in one pytest process at Linux's SCHED_IDLE from the start of pass 1 to their end: they
take only the CPU the passes leave idle (pass 1 keeps ~1.5 of the 2 cores busy, pass 2 ~1.1), and
a guard fails any of them that starts a process or opens a socket.
The soak (tests/test_soak.py, ~3.3 min of wall clock, ~15 % of one core) has a marker of its own,
``soak``: it runs beside pass 1 and the start of pass 2, in a pytest process of its own
(Makefile), not in pass 2. Of all the wall-clock tests it is the one meant to hold under load
(that is what a soak is for: its bounds are the vehicle's, e.g. failsafe within failsafe_s +
lease + 1 s), and beside the passes it costs no wall clock of its own.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings

# The property tests prove invariants, not speed (speed is `snorkel-hil perf`'s): no per-example
# deadline and no too-slow health check, which a test process that waits for CPU (SCHED_IDLE,
# or a loaded machine) would fail on the wall clock alone.
settings.register_profile("snorkel-suite", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("snorkel-suite")

REALTIME_FILES = {
    "test_bench_secure.py",
    "test_bus_fuzz.py",
    "test_bus_nodes.py",
    "test_bus_perf.py",
    "test_bus_realtime.py",
    "test_bus_rig.py",
    "test_bus_sigstop.py",
    "test_can_startup.py",
    "test_can_watchdog.py",
    "test_crash_recorder.py",
    "test_crash_vehicle.py",
    "test_link_perf.py",
    "test_link_presence.py",
    "test_link_pubsub.py",
    "test_link_veth.py",
    "test_log_recorder.py",
    "test_log_run.py",
    "test_station_bench.py",
    "test_station_pilot.py",
    "test_vehicle_link.py",
    "test_vehicle_link_commands.py",
    "test_vehicle_link_full.py",
}


SOAK_FILE = "test_soak.py"

#: The longest files of each pass, longest first (pass 1's 15-70 s of a worker, pass 2's 25-90 s),
#: handed out first so that a pass does not end on one of them while the other workers idle: pass 1
#: with ``--dist worksteal``, pass 2 with ``--dist loadfile --no-loadscope-reorder`` (Makefile;
#: without that flag xdist hands out pass 2's files by their number of tests, which put its 55 s
#: file last: 227 s against 211 s for this order, simulated from one run's durations, 2026-12-25).
LONG_FIRST = (
    # pass 1
    "test_campaign_engine.py",
    "test_replay.py",
    "test_bus_parity.py",
    "test_damaged_logs.py",
    # pass 2
    "test_log_run.py",
    "test_bus_fuzz.py",
    "test_vehicle_link_full.py",
    "test_bus_sigstop.py",
    "test_bus_nodes.py",
    "test_crash_recorder.py",
    "test_bus_rig.py",
    "test_bus_realtime.py",
    "test_bench_secure.py",
    "test_vehicle_link.py",
    "test_link_veth.py",
    "test_station_bench.py",
)


#: `make test` sets this for the in-process tests' own pytest process (INPROCESS_FILES): it runs at
#: SCHED_IDLE, so that it takes only CPU that the passes beside it leave idle.
SCHED_IDLE_ENV = "SNORKEL_TEST_SCHED_IDLE"


def pytest_configure(config: pytest.Config) -> None:
    if os.environ.get(SCHED_IDLE_ENV) == "1":
        try:
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))  # inherited by every thread it starts
        except OSError as err:
            raise pytest.UsageError(
                f"{SCHED_IDLE_ENV}=1: this process cannot run at SCHED_IDLE here ({err}); the in-process "
                "tests would then compete with the real-time ones (Makefile). Run them without it."
            ) from err
    config.addinivalue_line("markers", "realtime: asserts on wall-clock timing; the second pass of make test")
    config.addinivalue_line("markers", "soak: the 3-minute soak; beside the passes of make test")
    config.addinivalue_line("markers", "inprocess: no process, socket or wall clock; at SCHED_IDLE beside the passes")


def pytest_report_header(config: pytest.Config) -> str | None:
    if os.environ.get(SCHED_IDLE_ENV) == "1":
        return f"scheduling: SCHED_IDLE ({SCHED_IDLE_ENV}=1): CPU the other test processes leave idle"
    return None


@pytest.hookimpl(tryfirst=True)  # before `-m realtime` / `-m "not realtime"` selects on the marker
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.path.name in REALTIME_FILES:
            item.add_marker(pytest.mark.realtime)
        elif item.path.name == SOAK_FILE:
            item.add_marker(pytest.mark.soak)
        elif item.path.name in INPROCESS_FILES:
            item.add_marker(pytest.mark.inprocess)
    rank = {name: i for i, name in enumerate(LONG_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: the rest keep their order


#: Files whose tests run in this process only: no child process, no fork, no socket, no Zenoh session,
#: and no assertion on the wall clock (pure physics, control, codecs, configs, metrics, reports).
#: `make test` runs them in a pytest process of their own at Linux's SCHED_IDLE beside both passes
#: (Makefile), where they take only the CPU the passes leave idle; the guard below fails any of their
#: tests that starts a process or opens a socket, so a file cannot stay on this list by mistake.
INPROCESS_FILES = {
    "test_adaptation.py",
    "test_bad_input_cli.py",
    "test_campaign_perf_baseline.py",
    "test_campaign_spec.py",
    "test_campaign_verdict.py",
    "test_can_codec.py",
    "test_can_health.py",
    "test_can_nodes.py",
    "test_closed_loop.py",
    "test_config.py",
    "test_controllers.py",
    "test_fault_values.py",
    "test_fuzzy.py",
    "test_kernel_afsm.py",
    "test_kernel_plant.py",
    "test_layers.py",
    "test_link_keys.py",
    "test_link_secrets_checks.py",
    "test_log_cli.py",
    "test_log_metrics.py",
    "test_log_telemetry.py",
    "test_plant.py",
    "test_plots.py",
    "test_metrics_window.py",
    "test_record_columns.py",
    "test_reference_saturated.py",
    "test_robustness.py",
    "test_sensor_noise.py",
    "test_soak_schedule.py",
    "test_startup.py",
    "test_station_model.py",
    "test_suite_layout.py",
}


class OutOfProcess(RuntimeError):
    """An in-process test (INPROCESS_FILES) started a process or opened a socket."""


@pytest.fixture(autouse=True)
def _inprocess_guard(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch):
    """For an in-process test: a child process, fork, socket or Zenoh session raises OutOfProcess, and
    one that the test caught still fails it at teardown. Yields what it refused (None elsewhere)."""
    if request.node.get_closest_marker("inprocess") is None:
        yield None
        return
    import _posixsubprocess
    import socket
    import subprocess

    # matplotlib's first import on a machine builds its font cache (~/.cache/matplotlib) by running
    # fc-list, a child process: that is the machine's set-up, done here before the guard, not
    # something the plotting under test does (a fresh machine's in-process pass failed on it).
    import matplotlib.font_manager  # noqa: F401
    import zenoh

    seen: list[str] = []

    def refuse(what: str):
        def call(*_a, **_k):
            seen.append(what)
            raise OutOfProcess(f"{what} in an in-process test (tests/conftest.py INPROCESS_FILES)")

        return call

    child = refuse("a child process (subprocess / multiprocessing)")
    monkeypatch.setattr(_posixsubprocess, "fork_exec", child)  # multiprocessing's spawn and forkserver
    monkeypatch.setattr(subprocess, "_fork_exec", child)  # subprocess's own reference to it
    for name in ("fork", "forkpty", "posix_spawn", "posix_spawnp"):
        if hasattr(os, name):
            monkeypatch.setattr(os, name, refuse(f"os.{name}"))
    for name in ("bind", "connect", "connect_ex", "sendto"):
        monkeypatch.setattr(socket.socket, name, refuse(f"socket.{name}"))
    monkeypatch.setattr(zenoh, "open", refuse("a Zenoh session"))
    yield seen
    assert not seen, f"{request.node.nodeid}: {seen[0]}: move its file out of INPROCESS_FILES"
