"""Suite-wide set-up: which tests run in the serial real-time group.

`make test` runs the suite on two pytest-xdist workers (``--dist loadgroup``).  Tests whose
assertions involve the wall clock (real-time transport, failsafe and LINK LOST timing, the
operator's pty session, benchmarks run as smoke tests) all go to one xdist group, so they run one
after another on one worker and never two at a time; everything else (lockstep HIL runs, unit,
property and in-process closed-loop tests, whose results do not depend on timing) is spread over
both workers.  A file joins the group by being listed here or by ``pytestmark =
pytest.mark.realtime``.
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


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "realtime: asserts on wall-clock timing; runs in the serial xdist group")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.path.name in REALTIME_FILES or item.get_closest_marker("realtime"):
            item.add_marker(pytest.mark.realtime)
            item.add_marker(pytest.mark.xdist_group("realtime"))
