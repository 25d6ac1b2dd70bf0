"""Suite-wide set-up: which tests are real-time tests.

`make test` runs the suite in two passes (Makefile):
1. everything but the real-time tests on two pytest-xdist workers, one per core: lockstep HIL
   runs, unit, property and in-process closed-loop tests, whose results do not depend on timing
   and which keep a core busy;
2. the real-time tests (assertions on the wall clock: real-time transport, failsafe and LINK
   LOST timing, the operator's pty session, benchmarks run as smoke tests), a file per worker
   (``--dist loadfile``), never beside a CPU-bound test of pass 1.  They wait on the wall clock
   most of the time, so three files at once share two cores without starving each other.
A file is a real-time test by being listed here or by ``pytestmark = pytest.mark.realtime``.
The soak (tests/test_soak.py, ~3.3 min of wall clock, ~15 % of one core) has a marker of its own,
``soak``: it runs beside pass 1 and the start of pass 2, in a pytest process of its own
(Makefile), not in pass 2. Of all the wall-clock tests it is the one meant to hold under load
(that is what a soak is for: its bounds are the vehicle's, e.g. failsafe within failsafe_s +
lease + 1 s), and beside the passes it costs no wall clock of its own.
"""

from __future__ import annotations

import pytest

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
    "test_closed_loop.py",
    "test_damaged_logs.py",
    "test_robustness.py",
    "test_can_codec.py",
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


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "realtime: asserts on wall-clock timing; the second pass of make test")
    config.addinivalue_line("markers", "soak: the 3-minute soak; beside the passes of make test")


@pytest.hookimpl(tryfirst=True)  # before `-m realtime` / `-m "not realtime"` selects on the marker
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.path.name in REALTIME_FILES:
            item.add_marker(pytest.mark.realtime)
        elif item.path.name == SOAK_FILE:
            item.add_marker(pytest.mark.soak)
    rank = {name: i for i, name in enumerate(LONG_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: the rest keep their order
