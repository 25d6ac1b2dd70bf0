"""Real time over the bus agrees with in-process within the stated tolerance (docs/can.md):
every metric of every DOF within 5 % relative or 1e-4 absolute when the run's `timing` (run
--json) shows that real time changed none of the vehicle's steps; within 25 % or 1e-3 when it
names the steps it changed (run on the timer before their frames came, late SYNCs, resyncs,
stalls: a loaded machine).  Real time is data-triggered like lockstep, so on an unloaded machine
it is usually exact."""

import json
import subprocess
import sys
from pathlib import Path

from hil.runner import run_scenario

ROOT = Path(__file__).resolve().parents[1]
TOL_REL, TOL_ABS = 0.05, 1e-4
LOADED_TOL_REL, LOADED_TOL_ABS = 0.25, 1e-3
TIMING_KEYS = {"timer_steps", "late_syncs", "resyncs", "stalls"}


def test_realtime_metrics_agree_with_inproc_within_tolerance(tmp_path, record_property):
    src = (ROOT / "configs/scenarios/paper-5.1-square.toml").read_text()
    sc = tmp_path / "rt-5.1-square-30s.toml"
    sc.write_text(
        src.replace("duration_s = 160.0", "duration_s = 30.0")
        .replace("adaptation_window_s = 40.0", "adaptation_window_s = 10.0")
        .replace('name = "paper-5.1-square"', 'name = "rt-5.1-square-30s"')
    )
    r = subprocess.run(
        [
            str(Path(sys.executable).parent / "snorkel-hil"),
            "run",
            str(sc),
            "--controller",
            "yaw=afsm",
            "--transport",
            "realtime",
            "--bus",
            "udp",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    rt = json.loads(r.stdout)
    record_property("transport", rt["transport"])
    print("transport:", rt["transport"])
    assert rt["transport"] == "realtime-udp"
    assert rt["wall_s"] >= 30.0 - 0.5  # it really ran on the wall clock
    timing = rt["timing"]
    assert set(timing) == TIMING_KEYS and all(n >= 0 for n in timing.values()), timing
    record_property("timing", json.dumps(timing))
    print("timing:", timing)
    rel, tol_abs = (TOL_REL, TOL_ABS) if not any(timing.values()) else (LOADED_TOL_REL, LOADED_TOL_ABS)
    ref = run_scenario(str(sc), "yaw=afsm")
    for dof, m in ref["dofs"].items():
        for k, v in m.items():
            got = rt["dofs"][dof][k]
            assert abs(got - v) <= max(tol_abs, rel * abs(v)), (dof, k, got, v, timing)
