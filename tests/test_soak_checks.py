"""The soak's checks can fail: each judge of hil/soak.py fed a run that breaks its rule (thrust
while disarmed, a propeller still turning in failsafe, a growing process, a process left over)
says so, and passes the same run without the break.  Fast and in-process: no bench."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

from drivers import proto
from drivers.recorder import Recorder
from hil import soak as S
from hil.soak_watch import ProcSeries, growth, read_proc

VID = "soak-checks"
PERIOD = 0.1


def judge(tmp: Path, modes: list[str], setpoints: dict[int, list[float]], speeds: dict[int, list[float]], bits=None):
    """Run Soak._check_thrust on a synthetic run: mode per step, setpoint frames, true speeds."""
    log = tmp / "run.mcap"
    with Recorder(log) as rec:
        for k, w in speeds.items():
            rec.write(f"snorkel/{VID}/truth", proto.TruthState(sim_time_s=k * PERIOD, prop_speed_rad_s=w), k + 1)
    soak = S.Soak.__new__(S.Soak)
    soak.vid, soak.log, soak.period_s, soak.failsafe_action = VID, log, PERIOD, "hold_depth"
    soak.watch = SimpleNamespace(modes=[(0.0, k * PERIOD, m) for k, m in enumerate(modes)])
    soak.thrust = SimpleNamespace(setpoints_N=setpoints, fault_bits=bits or {}, frames=1, error=None)
    return soak._check_thrust()


def run_of(disarmed_sp: float, failsafe_port_speed: float, bits=None):
    modes = ["armed"] * 5 + ["disarmed"] * 10 + ["armed"] * 5 + ["failsafe"] * 10
    setpoints = {k: [disarmed_sp if m == "disarmed" else 3.0] * 4 for k, m in enumerate(modes)}
    speeds = {
        k: {"armed": [100.0] * 4, "disarmed": [0.0] * 4, "failsafe": [failsafe_port_speed, 0.0, 200.0, 200.0]}[m]
        for k, m in enumerate(modes)
    }
    return modes, setpoints, speeds, bits


def test_thrust_judge_passes_a_clean_run_and_counts_what_it_judged(tmp_path):
    modes, sp, w, _ = run_of(0.0, 0.5)
    for k, m in enumerate(modes):
        if m == "failsafe":
            sp[k] = [0.0, 0.0, 3.0, 3.0]  # hold_depth: vertical thrusters still work
    r = judge(tmp_path, modes, sp, w)
    assert r["ok"] and r["problem_count"] == 0
    assert r["steps_judged"] == {"disarmed": 8, "failsafe": 8}
    assert r["world_steps_judged"]["disarmed"] == 10 - S.SPIN_DOWN_STEPS
    assert r["world_steps_judged"]["failsafe"] == 10 - S.SPIN_DOWN_STEPS


def test_thrust_judge_catches_a_setpoint_while_disarmed_and_a_propeller_turning_in_failsafe(tmp_path):
    modes, sp, w, _ = run_of(0.5, 50.0)
    r = judge(tmp_path, modes, sp, w)
    assert not r["ok"]
    assert any("disarmed: setpoints" in p for p in r["problems"])
    assert any("failsafe: true propeller speeds" in p for p in r["problems"])


def test_a_propeller_reported_stuck_is_left_out_of_the_world_side(tmp_path):
    from drivers.nodes import FAULT_STUCK

    modes, sp, w, _ = run_of(0.0, 50.0)
    for k, m in enumerate(modes):
        if m == "failsafe":
            sp[k] = [0.0, 0.0, 3.0, 3.0]
    bits = {k: [FAULT_STUCK, 0, 0, 0] for k in range(len(modes))}
    r = judge(tmp_path, modes, sp, w, bits)
    assert r["problem_count"] == 0 and r["world_stuck_propellers_excluded"] > 0


def test_growth_reports_the_slope_and_spans_after_the_warm_up():
    s = ProcSeries("vehicle", 1, [(60.0 * i, (100 + 2 * i) * 2**20, 20 + i % 2, 10) for i in range(11)])
    g = growth(s, after_s=120.0)
    assert g["samples"] == 9 and abs(g["rss_mib_per_min"] - 2.0) < 1e-9
    assert g["rss_mib_span"] == 16.0 and g["fds_span"] == 1 and g["threads_span"] == 0
    assert g["fds_growth"] == 0.0 and g["threads_growth"] == 0.0
    assert growth(s, after_s=1e9) == {"samples": 0}


def test_an_exited_process_not_yet_reaped_gives_no_sample():
    """A zombie's /proc status has no VmRSS: sampled as 0 MiB it pulled a soak's RSS slope down."""
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    try:
        deadline = time.monotonic() + 10
        while Path(f"/proc/{p.pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z":
            assert time.monotonic() < deadline
            time.sleep(0.02)
        assert read_proc(p.pid) is None
    finally:
        p.wait()
    me = read_proc(os.getpid())
    assert me is not None and me[0] > 10 * 2**20 and me[1] > 0 and me[2] >= 1


def test_a_burst_of_threads_is_not_growth_but_threads_that_stay_are():
    burst = [10] * 10 + [20] * 3 + [10] * 10  # a reconnect's or a command burst's threads, gone again
    stay = [10] * 10 + [11, 12, 13, 14, 15] + [16] * 8  # one more thread now and then, never closed
    g = growth(ProcSeries("vehicle", 1, [(float(i), 2**20, 20, n) for i, n in enumerate(burst)]), 0.0)
    assert g["threads_span"] == 10 and g["threads_growth"] == 0.0
    g = growth(ProcSeries("vehicle", 1, [(float(i), 2**20, 20, n) for i, n in enumerate(stay)]), 0.0)
    assert g["threads_growth"] == 6.0 > S.THREADS_GROWTH


def test_a_process_naming_the_vehicle_id_is_found_left_over():
    p = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)", "soak-left-over-id"])
    try:
        assert any(str(p.pid) in line for line in S._left_over([], "soak-left-over-id"))
    finally:
        p.kill()
        p.wait()
    assert S._left_over([p.pid], "soak-left-over-id") == []


def judge_log(tmp: Path, published: list[str], logged: list[str], cut_at_wall: float = 10.0):
    """Run Soak._check_log on a synthetic run: one command and its reply, the vehicle's published
    events (its stats), the events the log holds, a 3 s cut; each event is stamped 1 s apart."""
    log = tmp / "run.mcap"
    stamp = {text: int((i + 1) * 1e9) for i, text in enumerate(dict.fromkeys(published + logged))}
    tmp.mkdir(exist_ok=True)
    with Recorder(log) as rec:
        rec.write(f"snorkel/{VID}/station/cmd", proto.Command(id="c1"), 1)
        rec.write(f"snorkel/{VID}/station/reply", proto.CommandReply(id="c1", applied=True), 2)
        for i, text in enumerate(logged):
            rec.write(f"snorkel/{VID}/events", proto.Event(stamp_ns=stamp[text], source="vehicle", text=text), 3 + i)
    soak = S.Soak.__new__(S.Soak)
    soak.vid, soak.log = VID, log
    soak.rb = SimpleNamespace(log_ok=True)
    soak.station = SimpleNamespace(outcomes={"c1": "applied"})
    soak.cut_log = [{"at_wall": cut_at_wall, "restore_wall": cut_at_wall + 3.0}]
    soak.info = {"stats": {"vehicle": {"link_events": published}}}
    direct = [(0.0, proto.Event(stamp_ns=stamp[t], source="vehicle", text=t)) for t in published]
    soak.watch = SimpleNamespace(events=direct)
    return soak._check_log()


EVENTS = [f"event {i}" for i in range(1, 16)]


def test_log_judge_passes_a_log_with_every_event_the_vehicle_published(tmp_path):
    res = judge_log(tmp_path, EVENTS, EVENTS)
    assert res["ok"] and res["log_check_exit"] == 0 and res["events_in_log"] == 15


def test_log_judge_fails_an_event_missing_even_one_published_during_a_cut(tmp_path):
    # event 11 was published at 11 s, inside the cut (10-13 s): missing, and said to be in a cut
    res = judge_log(tmp_path, EVENTS, [t for t in EVENTS if t != "event 11"])
    assert not res["ok"]
    assert res["events_missing"] == 1 and res["events_missing_published_during_cuts"] == 1


def test_log_judge_fails_an_event_logged_twice_or_never_published(tmp_path):
    twice = judge_log(tmp_path / "twice", EVENTS, EVENTS + ["event 3"])
    assert not twice["ok"] and twice["events_in_log_twice"] == 1
    foreign = judge_log(tmp_path / "foreign", EVENTS[:-1], EVENTS)
    assert not foreign["ok"] and foreign["events_in_log_not_published"] == 1 and foreign["events_missing"] == 0
