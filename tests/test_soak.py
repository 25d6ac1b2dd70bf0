"""`snorkel-hil soak --minutes 3`: the real-time bench under the seeded mix of hil/soak_schedule.py,
end to end (world, vehicle, tether, recorder as processes; the scripted station at 20 Hz;
tether cuts through its control socket; malformed frames on the bus).  Exit 0 means every check
of hil/soak.py held; the test also asserts the figures each check rests on, so a check that
judged nothing (no long cut, no disarmed step, no event) fails here too.

Marked ``soak`` (tests/conftest.py): `make test` runs it in a pytest process of its own beside
the CPU-bound first pass; it takes ~3.3 min of wall clock, mostly waiting, and is meant to hold
under that load.  The 30-minute figures are in
docs/reliability.md ("Soak").
"""

from __future__ import annotations

import contextlib
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_bus_rig import ENV, ROOT, needs_bus, snorkel  # noqa: E402
from test_log_run import cli  # noqa: E402

MINUTES = 3


@pytest.fixture(scope="module")
def soak(tmp_path_factory) -> tuple[int, dict, str]:
    tmp = tmp_path_factory.mktemp("soak")
    p = cli(
        "soak",
        "--minutes",
        str(MINUTES),
        "--seed",
        "7",
        "--json",
        "--log",
        str(tmp / "soak.mcap"),
        "--secrets",
        str(tmp / "secrets"),
        timeout=MINUTES * 60 + 150,
    )
    rep = json.loads(p.stdout) if p.stdout.startswith("{") else {}
    return p.returncode, rep, p.stderr


@needs_bus
def test_a_three_minute_soak_passes_every_check(soak):
    code, rep, err = soak
    failed = {k: v for k, v in rep.get("checks", {}).items() if not v["ok"]}
    assert code == 0 and rep["ok"], f"exit {code}; failed checks: {json.dumps(failed)[:3000]}; {err[-2000:]}"
    assert not rep["errors"]


@needs_bus
def test_every_command_was_answered_or_timed_out_at_20_hz(soak):
    c = soak[1]["checks"]["commands"]
    assert c["lost"] == 0 and c["wrong_reply_id"] == 0 and c["replies_not_one"] == 0
    assert c["answered"] + c["timed_out"] == c["sent"]
    assert 19.0 <= c["rate_hz"] <= 21.5
    assert c["sent"] >= 0.9 * 20 * (MINUTES * 60 - 8)
    assert c["bad_inputs_applied"] == [] and c["by_purpose"]["bad_input"]["rejected"] > 50
    # every fault kind was applied by the world at least once
    from drivers.nodes import FAULT_KINDS

    assert all(c["by_purpose"][f"fault_{k}"]["applied"] >= 1 for k in FAULT_KINDS)


@needs_bus
def test_every_long_cut_brought_failsafe_in_time_and_no_short_one_did(soak):
    f = soak[1]["checks"]["failsafe"]
    assert f["long_cuts"] >= 2 and f["short_cuts"] >= 2 and f["problems"] == []
    assert f["latency_s_max"] <= f["bound_s"]
    # failsafe_s = 1 s counts from the last station message the vehicle heard, which left up to one
    # command period (1/20 s) before the cut: a failsafe sooner than that would be a false one.
    assert f["latency_s_min"] >= 1.0 - 1.0 / 20
    assert f["rearms_applied"] == f["long_cuts"] + f["short_cuts"]


@needs_bus
def test_no_thrust_on_the_bus_while_disarmed_or_in_failsafe(soak):
    t = soak[1]["checks"]["no_thrust"]
    assert t["problem_count"] == 0
    assert t["steps_judged"]["disarmed"] >= 20 and t["steps_judged"]["failsafe"] >= 20
    assert t["world_steps_judged"]["disarmed"] >= 20 and t["world_steps_judged"]["failsafe"] >= 10
    assert t["world_true_speed_rad_s_max"] <= t["world_bound_rad_s"]


@needs_bus
def test_the_log_passes_log_check_and_holds_every_command_reply_and_event(soak):
    lg = soak[1]["checks"]["log"]
    assert lg["log_check_exit"] == 0 and lg["commands_missing"] == 0 and lg["replies_missing"] == 0
    assert lg["events_missing"] == 0 and lg["events_in_log_not_published"] == 0 and lg["events_in_log_twice"] == 0
    assert lg["events_published"] > 1000
    # those published while a long cut held the recorder's link too: recovered once the link is back
    assert lg["events_in_log"] == lg["events_published"]


@needs_bus
def test_every_malformed_frame_was_counted_by_world_and_vehicle(soak):
    b = soak[1]["checks"]["bad_frames"]
    assert sum(b["sent"].values()) > 500
    for side in ("world", "vehicle"):
        assert b[side]["over"] == {} and 0 <= b[side]["short"] <= b[side]["kernel_drops"]


@needs_bus
def test_resources_stay_within_bounds_after_warm_up_and_nothing_is_left(soak):
    r = soak[1]["checks"]["resources"]
    assert r["problems"] == []
    assert set(r["processes"]) >= {"vehicle", "world", "tether", "recorder"}
    assert soak[1]["checks"]["processes"]["left"] == []


def _cmdline(p) -> list[str]:
    """A process's command line; [] for one that ended or is a zombie (a short-lived helper such as
    `ip` or `unshare` may be either by the time it is read)."""
    try:
        return p.cmdline()
    except psutil.Error:
        return []


def _descendants(pid: int) -> list:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.Error:
        return []


def _alive(p) -> bool:
    """Still running and not a zombie (one that ends while it is looked at is not alive)."""
    try:
        return p.is_running() and p.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


@needs_bus
def test_a_sigterm_stops_the_soak_and_everything_it_started_and_is_not_a_pass(tmp_path):
    """Stopped mid-run (an operator's Ctrl-C, CI's timeout): world, vehicle, tether and recorder
    end within the bench's stop grace, and the exit is not 0: there is no verdict. (Before, the
    soak waited for its world and vehicle to end on their own, for as long as the scenario.)"""
    p = subprocess.Popen(
        snorkel()
        + [
            "soak",
            "--minutes",
            "3",
            "--seed",
            "8",
            "--log",
            str(tmp_path / "s.mcap"),
            "--secrets",
            str(tmp_path / "k"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
        cwd=ROOT,
    )
    try:
        proc = psutil.Process(p.pid)
        deadline = time.monotonic() + 90
        names: set[str] = set()
        while time.monotonic() < deadline and not {"world", "vehicle", "tether", "record"} <= names:
            time.sleep(0.5)
            names = {c[2] for c in map(_cmdline, proc.children(recursive=True)) if len(c) > 2 and "snorkel-hil" in c[1]}
        assert {"world", "vehicle", "tether", "record"} <= names, names
        time.sleep(5.0)  # the schedule under way
        kids = proc.children(recursive=True)
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:  # the test failed before its own SIGTERM: the soak's whole tree goes
            tree = _descendants(p.pid)
            p.kill()
            p.communicate()
            for k in tree:
                with contextlib.suppress(psutil.Error):
                    k.kill()
    assert p.returncode == 1, err[-2000:]
    assert "before its verdict: not a pass" in err, err[-2000:]
    left = [k.pid for k in kids if _alive(k)]
    assert left == []
