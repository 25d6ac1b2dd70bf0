"""How `run --transport lockstep|realtime` waits for its world and vehicle (hil/transport/bus_run.py
_wait_all): a child that fails ends the wait at once, so the run stops and says which one and
why, instead of waiting out its peer (a 30-minute soak whose world stopped at step 4 waited 45
minutes for its vehicle, stepping on its timer); children that end normally are all waited for."""

from __future__ import annotations

import subprocess
import time

from hil.transport.bus_run import _wait_all


def _procs(**cmds: str) -> dict[str, subprocess.Popen]:
    return {name: subprocess.Popen(["sh", "-c", c]) for name, c in cmds.items()}


def test_a_failing_child_ends_the_wait_long_before_its_peer_would():
    procs = _procs(vehicle="sleep 60", world="sleep 0.2; exit 3")
    try:
        t0 = time.monotonic()
        assert _wait_all(procs, limit_s=120.0) == ["world"]
        assert time.monotonic() - t0 < 30.0  # the peer's 60 s, not waited out
        assert procs["vehicle"].poll() is None  # still running: the caller stops it (its finally)
    finally:
        for p in procs.values():
            p.kill()
            p.wait()


def test_children_that_end_normally_are_all_waited_for():
    procs = _procs(vehicle="sleep 0.6", world="sleep 0.1")
    assert _wait_all(procs, limit_s=30.0) == []
    assert all(p.returncode == 0 for p in procs.values())


def test_children_past_the_limit_are_killed_and_reported():
    procs = _procs(vehicle="sleep 60", world="sleep 60")
    assert sorted(_wait_all(procs, limit_s=0.3)) == ["vehicle", "world"]
    assert all(p.returncode is not None and p.returncode < 0 for p in procs.values())


def test_on_a_bench_that_restarts_a_crashed_vehicle_the_world_is_waited_for_not_stopped():
    """end_on_failure=False (the operator bench, hil/bench_run.py restart_process): a killed vehicle
    does not end the run; the world runs on until it ends, and the vehicle is reported failed."""
    procs = _procs(vehicle="exit 9", world="sleep 0.8")
    t0 = time.monotonic()
    assert _wait_all(procs, limit_s=30.0, end_on_failure=False) == ["vehicle"]
    assert time.monotonic() - t0 >= 0.7 and procs["world"].returncode == 0
