"""Stuck and delayed sensor data (hil/vehicle.py VehicleSoftware._check_data, hil/health.py), in-process.

The same VehicleSoftware runs over the bus (tests/test_bus_faults.py checks it there); here the
in-process runs check the detection instants and that healthy runs never trip it.
"""

from __future__ import annotations

import pytest

from hil.health import HealthConfig, safe_action
from hil.runner import Bench, run_inproc
from hil.vehicle_inputs import VehicleInputs

PERIOD = 0.1
EPS = 1e-6


def _states(scenario: str, ctl: str = "yaw=afsm"):
    out = []
    run_inproc(
        Bench.load(scenario, ctl),
        on_output=lambda k, truth, vehicle, o: out.append(
            (round(k * PERIOD, 6), dict(o.node_states), o.safe.horizontal, o.safe.reason)
        ),
    )
    return out


def test_stuck_and_delayed_gyro_are_faults_over_exactly_the_stated_steps():
    h = _states("fault-signals")
    n = HealthConfig().stuck_samples
    for t_on, t_off, why in ((8.0 + (n - 2) * PERIOD, 11.0, "stuck: "), (28.5, 31.0, "delayed 0.50 s")):
        win = [x for x in h if t_on - 1.0 - EPS <= x[0] < t_off + 1.0 - EPS]
        assert [(t, s["gyro"]) for t, s, _, _ in win] == [
            (t, "fault" if t_on - EPS <= t < t_off - EPS else "ok") for t, _, _, _ in win
        ]
        for _t, s, horiz, reason in win:
            assert horiz == ("zero" if s["gyro"] == "fault" else "control")
            assert (f"fault: gyro ({why}" in reason) == (s["gyro"] == "fault")


@pytest.mark.parametrize("name", ["paper-5.1-square", "paper-5.3-square"])
@pytest.mark.parametrize("ctl", ["pi", "afsm-aw"])
def test_healthy_runs_never_trip_the_data_checks(name, ctl):
    assert all(all(v == "ok" for v in s.values()) for _, s, _, _ in _states(name, ctl))


def test_stuck_needs_every_signal_identical_and_a_noisy_node():
    inp = VehicleInputs()
    for k in range(20):  # yaw rate frozen, roll rate noisy: not stuck
        inp.ingest(
            "GYRO_RATES",
            {"roll_rate_rad_s": 0.001 * (k % 3), "pitch_rate_rad_s": 0.0, "yaw_rate_rad_s": 0.1, "step": k},
            k * PERIOD,
        )
    assert inp.same_run["gyro"] == 1
    for k in range(20, 40):
        inp.ingest(
            "GYRO_RATES",
            {"roll_rate_rad_s": 0.0, "pitch_rate_rad_s": 0.0, "yaw_rate_rad_s": 0.1, "step": k},
            k * PERIOD,
        )
        inp.ingest("PRESSURE_DEPTH", {"depth_m": 1.0, "heave_velocity_m_s": 0.0, "step": k}, k * PERIOD)
    assert inp.same_run["gyro"] == 20 and inp.same_run["pressure"] == 20
    assert "pressure" not in HealthConfig().stuck_nodes


def test_fault_sensor_gets_the_lost_action():
    s = safe_action({"gyro": "ok", "hmr3000": "ok", "pressure": "fault", "dvl": "ok"}, {"pressure": "delayed 0.40 s"})
    assert (s.horizontal, s.vertical, s.reason) == ("control", "zero", "fault: pressure (delayed 0.40 s)")
    s = safe_action({"gyro": "fault", "dvl": "lost"}, {"gyro": "stuck: 8 identical frames"})
    assert s.horizontal == "zero" and s.reason == "lost: dvl; fault: gyro (stuck: 8 identical frames)"
