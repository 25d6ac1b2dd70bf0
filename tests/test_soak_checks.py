"""The soak's checks can fail: each judge of hil/soak.py fed a run that breaks its rule (thrust
while disarmed, a propeller still turning in failsafe, a growing process, a process left over)
says so, and passes the same run without the break.  Fast and in-process: no bench."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

from drivers import proto
from drivers.recorder import Recorder
from hil import soak as S
from hil.soak_watch import ProcSeries, growth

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
