"""The real vehicle process over the link at 50 Hz (control period 0.02 s, telemetry 50 Hz): real
world + vehicle processes on the udp bus in a private namespace, realtime clock, a station joined
through the tether (tests/scripts/link_session_full.py).

clean (TCP tether): late-joiner snapshot; no loss at 50 Hz; InjectFault applied by the world (and a
bad one rejected); start_scenario; a mid-scenario controller switch without a thrust bump; a cut ->
failsafe within the configured 1 s, kept after the restore until `rearm`; the vehicle's own record
has every step; marker; stop_scenario.
lossy (UDP locator, 100 ms latency, 5 % datagram loss): what the station receives equals the
vehicle's record, in order; the vehicle stays armed and in control; a retried command gets through.
"""

import shutil
from pathlib import Path

import numpy as np
import pytest
from netns_session import run_session

HERE = Path(__file__).resolve().parent
pytestmark = pytest.mark.skipif(shutil.which("unshare") is None, reason="needs unshare for a private namespace")


def _session(mode: str) -> dict:
    out = run_session(HERE / "scripts" / "link_session_full.py", mode, timeout_s=240)
    assert "error" not in out, out
    assert out["transport"] == "realtime-udp"
    return out


def test_clean_tether_50hz_commands_cut_and_bumpless_switch():
    o = _session("clean")
    period = o["period"]
    # late joiner: configuration and state in one reply
    sn = o["snapshot"]
    assert sn["mode"] == "disarmed" and sn["scenario"] == "full-run" and sn["period"] == period
    assert sn["yaw"] == "pi" and "Kp" in sn["yaw_gains"]
    assert sn["control_step"] > 0 and sn["n_dofs"] == 3 and sn["n_thrusters"] == 4 and sn["n_nodes"] == 8
    assert sn["state_stamp"] > 0 and sn["bus_transport"] == "udp" and sn["bus_rx"] > 0
    # 50 Hz, no loss: every control step from arm to cut arrived, in order
    w = o["window"]
    assert len(w) > 200 and w == list(range(w[0], w[-1] + 1))
    # commands
    assert o["arm"][0]
    assert o["fault"][0] and "applied by the world" in o["fault"][1]
    assert o["world_faults"] == {"applied": 1, "rejected": 0}
    assert o["fault_bad"][0] is False and "thruster" in o["fault_bad"][1]
    assert o["start"][0] and o["switch"][0]
    # every step recorded by the vehicle, cut or not
    assert o["record_steps"] == o["n_steps"] and o["record_t_ok"]
    # cut -> failsafe (hold_depth: horizontal thrust zero) within the configured 1 s
    p, s = np.array(o["setpoint_port"]), np.array(o["setpoint_stbd"])
    zero = (p == 0.0) & (s == 0.0)
    k_cut = o["k_cut"]
    assert not zero[int(k_cut) - 50 : int(k_cut)].any()  # controlling before the cut
    k_fs = next(i for i in range(int(k_cut), len(p)) if zero[i])
    delay_s = (k_fs - k_cut) * period
    print(f"failsafe {delay_s:.3f} s after the cut")
    assert 0.3 < delay_s <= 1.0 + 2 * period
    assert [e for e in o["link_events"] if e.startswith("FAILSAFE")]
    # no re-arm until commanded
    assert o["rejoined"]
    assert o["mode_after_restore"][0] == "failsafe"
    assert o["arm_after_restore"][0] is False and "rearm" in o["arm_after_restore"][1]
    assert o["rearm"][0] and o["mode_after_rearm"] == "armed"
    k_re = next(i for i in range(k_fs, len(p)) if not zero[i])
    assert zero[k_fs:k_re].all() and (k_re - k_fs) * period > 2.0  # held through the restore
    assert o["marker"][0] and "MARKER: full-run marker" in o["events"]
    assert o["stop"][0] and o["mode_after_stop"][2] == ""
    # bumpless switch: the yaw demand's change around the switch is within normal step-to-step changes
    tau = np.array(o["yaw_tau"])
    ks = o["switch_step"]
    d = np.abs(np.diff(tau))
    around = d[ks - 2 : ks + 3].max()
    normal = d[ks - 100 : ks - 3]  # the 2 s before the switch
    print(
        f"yaw tau change around the switch {around:.4f} N m; before it: p99 {np.percentile(normal, 99):.4f}, "
        f"max {normal.max():.4f} N m"
    )
    assert around <= normal.max()


def test_lossy_udp_tether_view_correct_and_vehicle_in_control():
    o = _session("lossy")
    assert o["arm"][0]
    steps = o["lossy_steps"]
    assert len(steps) > 100 and steps == sorted(steps) and len(set(steps)) == len(steps)
    expected = steps[-1] - steps[0] + 1
    loss = 1 - len(steps) / expected
    lat = np.array(o["lossy_latency_ms"])
    print(
        f"lossy: {loss:.1%} of control samples lost, latency p50 {np.median(lat):.0f} ms "
        f"p99 {np.percentile(lat, 99):.0f} ms, tether dropped {o['tether']['datagrams_dropped']} datagrams; "
        f"station joined at step {o['step_at_join']}, command at step {o['step_at_cmd']} of {o['n_steps']}"
    )
    assert o["tether"]["datagrams_dropped"] > 0
    assert loss < 0.2
    assert np.median(lat) >= 100.0
    # the station's view is the vehicle's: every sample equals the vehicle's record of that step
    tau = np.array(o["yaw_tau"])
    assert all(tau[int(k)] == v for k, v in o["lossy_tau"].items())
    # the vehicle keeps control: armed throughout, horizontal thrust never zeroed in the window
    assert o["modes_after_arm"] == ["armed"]
    p, s = np.array(o["setpoint_port"]), np.array(o["setpoint_stbd"])
    win = slice(steps[0], steps[-1] + 1)
    assert not ((p[win] == 0.0) & (s[win] == 0.0)).any()
    # the retried command (7 tries of 1.5 s) went out with the whole retry budget of the run still ahead
    left_s = (o["n_steps"] - o["step_at_cmd"]) * o["period"]
    assert left_s > 7 * 1.5, f"station joined at step {o['step_at_join']}: only {left_s:.1f} s of the run left"
    assert o["cmd_under_loss"][0], o["cmd_under_loss"]
    assert o["record_steps"] == o["n_steps"] and o["record_t_ok"]
