"""CAN error states (issue 14): fault confinement of each emulated node (drivers/can_errors.py), its
EMCY reports, the vehicle's rule (hil/can_error_rule.py, configs/can_errors.toml) and what the
station shows; each transition and its timing."""

from __future__ import annotations

import math

import pytest

from drivers.can_codec import CanCodec, frame_bits
from drivers.can_errors import (
    BUS_OFF,
    EMCY_BUS_OFF_RECOVERED,
    EMCY_ERROR_PASSIVE,
    EMCY_ERROR_RESET,
    ERROR_ACTIVE,
    ERROR_FRAME_BITS,
    ERROR_PASSIVE,
    ErrorCounters,
    controller_for,
    recovery_s,
)
from hil.can_error_rule import BUS_OFF_FAULT, CanErrorMonitor
from hil.config import CanErrorRule, FaultSpec, load_can_errors

CODEC = CanCodec()
GYRO_BITS = frame_bits(CODEC.length("GYRO_RATES"))


# ---------------------------------------------------------------- counters (ISO 11898-1 rules)
def test_tec_crosses_to_error_passive_after_16_and_bus_off_after_32_transmit_errors():
    c = ErrorCounters()
    states = []
    for _ in range(32):
        c = c.tx_error()
        states.append(c.state)
    assert states[14] == ERROR_ACTIVE and c.tec == 256  # 15 errors: TEC 120
    assert states[15] == ERROR_PASSIVE  # 16: TEC 128 > 127
    assert states[30] == ERROR_PASSIVE and states[31] == BUS_OFF  # 31: 248; 32: 256 > 255


def test_tec_decrements_per_success_never_below_zero_and_passive_ends_at_127():
    c = ErrorCounters(tec=128)
    assert c.state == ERROR_PASSIVE
    c = c.tx_success()
    assert (c.tec, c.state) == (127, ERROR_ACTIVE)
    assert ErrorCounters().tx_success().tec == 0


def test_rec_makes_a_node_passive_but_never_bus_off_and_a_success_sets_it_back_to_119():
    c = ErrorCounters()
    for _ in range(500):
        c = c.rx_error()
    assert (c.rec, c.state) == (500, ERROR_PASSIVE)
    c = c.rx_success()
    assert (c.rec, c.state) == (119, ERROR_ACTIVE)
    assert ErrorCounters(rec=5).rx_success().rec == 4


def test_bus_off_recovery_is_128_times_11_recessive_bits_2_816_ms_at_the_dbc_bitrate():
    assert CODEC.bitrate == 500_000
    assert recovery_s(CODEC.bitrate) == pytest.approx(2.816e-3, abs=1e-12)


def test_dbc_names_the_emcy_codes_the_nodes_send():
    for node in ("gyro", "thruster_port", "dvl"):
        choices = CODEC.choices(f"EMCY_{node.upper()}", "error_code")
        assert choices == {
            EMCY_ERROR_RESET: "error_reset",
            EMCY_ERROR_PASSIVE: "can_error_passive",
            EMCY_BUS_OFF_RECOVERED: "recovered_from_bus_off",
        }


# ---------------------------------------------------------------- one node's controller
def _frames(t):
    return [("GYRO_RATES", {"roll_rate_rad_s": 0.0, "pitch_rate_rad_s": 0.0, "yaw_rate_rad_s": 0.0, "step": 1.0})]


def test_a_healthy_node_passes_its_frames_unchanged():
    can = controller_for("gyro", CODEC)
    fr = _frames(0.0)
    assert can.transmit(0.0, fr) is fr
    assert (can.state, can.counters, can.transitions) == (ERROR_ACTIVE, ErrorCounters(), [])


def test_every_frame_corrupted_goes_bus_off_after_32_attempts_on_the_first_frame_and_drops_it():
    can = controller_for("gyro", CODEC)
    out = can.transmit(1.0, _frames(1.0), corrupt=1.0)
    assert out == []
    per_attempt_s = (GYRO_BITS + ERROR_FRAME_BITS) / CODEC.bitrate
    passive, off = can.transitions
    assert passive.state == ERROR_PASSIVE and passive.t_s == pytest.approx(1.0 + 16 * per_attempt_s)
    assert off.state == BUS_OFF and off.t_s == pytest.approx(1.0 + 32 * per_attempt_s) and off.tec == 256
    # frames asked for while bus-off are dropped; 0.1 s later it has recovered (2.816 ms) and retries
    assert can.transmit(1.0 + 32 * per_attempt_s + 1e-3, _frames(1.0)) == []
    out = can.transmit(1.1, _frames(1.1), corrupt=0.0)
    rec = can.transitions[2]
    assert rec.state == ERROR_ACTIVE and rec.t_s == pytest.approx(off.t_s + recovery_s(CODEC.bitrate))
    assert [f[0] for f in out] == ["EMCY_GYRO", "GYRO_RATES"]
    assert out[0][1]["error_code"] == EMCY_BUS_OFF_RECOVERED and out[0][1]["error_register"] == 0x11


def test_half_the_attempts_corrupted_cycles_passive_bus_off_recovered_at_the_computed_times():
    """Attempts 1, 3, 5, ... fail (every 2nd), each failed frame is retried once: TEC +8 -1 = +7 per
    frame from the 2nd frame on.  At 10 Hz with one frame an instant: passive on the frame where
    7 (n - 2) + 8 > 127 (n = 20), bus-off where TEC > 255, recovery 2.816 ms later."""
    can = controller_for("gyro", CODEC)
    sent = []
    for k in range(100):
        t = round(1.0 + 0.1 * k, 10)
        sent.append((t, [f[0] for f in can.transmit(t, _frames(t), corrupt=0.5)], can.counters.tec))
    first = can.transitions[0]
    n = next(n for n in range(2, 100) if 7 * (n - 2) + 8 > 127)
    assert (n, first.state) == (20, ERROR_PASSIVE)
    assert first.t_s == pytest.approx(1.0 + (n - 1) * 0.1 + (GYRO_BITS + ERROR_FRAME_BITS) / CODEC.bitrate)
    assert [t.state for t in can.transitions[:4]] == [ERROR_PASSIVE, BUS_OFF, ERROR_ACTIVE, ERROR_PASSIVE]
    off, rec = can.transitions[1], can.transitions[2]
    assert rec.t_s - off.t_s == pytest.approx(recovery_s(CODEC.bitrate))
    # the EMCY 0x8120 goes out first on the frame after passive is entered; every data frame that was
    # asked for while not bus-off got through (retransmission), so the node never falls silent
    emcy_at = [t for t, names, _ in sent if "EMCY_GYRO" in names]
    assert emcy_at[0] == pytest.approx(1.0 + n * 0.1)
    assert sum(1 for _, names, _ in sent if "GYRO_RATES" not in names) == can.bus_offs
    assert can.bus_offs >= 2


def test_after_the_fault_the_counters_decay_and_error_reset_is_reported_on_leaving_passive():
    can = controller_for("gyro", CODEC)
    t = 1.0
    while can.state != ERROR_PASSIVE:
        can.transmit(t, _frames(t), corrupt=0.5)
        t += 0.1
    out_codes = []
    for _ in range(200):
        out = can.transmit(t, _frames(t), corrupt=0.0)
        out_codes += [int(f[1]["error_code"]) for f in out if f[0] == "EMCY_GYRO"]
        t += 0.1
    assert can.state == ERROR_ACTIVE and can.counters.tec == 0
    assert out_codes[-1] == EMCY_ERROR_RESET


# ---------------------------------------------------------------- the vehicle's rule
RULE = CanErrorRule(bus_off_count=2, bus_off_window_s=10.0, quiet_s=3.0)


def test_rule_numbers_come_from_configs():
    assert load_can_errors() == RULE


def test_rule_passive_is_a_warning_one_bus_off_is_reported_two_within_the_window_are_a_fault():
    m = CanErrorMonitor(RULE)
    assert m.state("gyro", 0.0) == "error_active"
    m.report("gyro", EMCY_ERROR_PASSIVE, 1.0)
    assert m.state("gyro", 1.0) == "error_passive"
    m.report("gyro", EMCY_BUS_OFF_RECOVERED, 2.0)
    assert m.state("gyro", 2.0) == "bus_off" and m.bus_offs("gyro") == 1
    m.report("gyro", EMCY_BUS_OFF_RECOVERED, 11.9)  # 9.9 s later: within 10 s
    assert m.state("gyro", 11.9) == BUS_OFF_FAULT
    assert m.state("gyro", 11.9 + 2.99) == BUS_OFF_FAULT
    assert m.state("gyro", 11.9 + 3.0) == "error_active"  # quiet_s without a report: recovered
    assert m.state("dvl", 20.0) == "error_active"  # other nodes untouched


def test_rule_two_bus_offs_further_apart_than_the_window_are_no_fault():
    m = CanErrorMonitor(RULE)
    m.report("gyro", EMCY_BUS_OFF_RECOVERED, 1.0)
    m.report("gyro", EMCY_BUS_OFF_RECOVERED, 11.2)
    assert m.state("gyro", 11.2) == "bus_off"


def test_rule_a_new_report_during_the_fault_restarts_the_quiet_time_and_error_reset_clears_passive():
    m = CanErrorMonitor(RULE)
    for t in (1.0, 2.0):
        m.report("gyro", EMCY_BUS_OFF_RECOVERED, t)
    m.report("gyro", EMCY_ERROR_PASSIVE, 4.0)
    assert m.state("gyro", 6.5) == BUS_OFF_FAULT  # 2.5 s after the passive report
    assert m.state("gyro", 7.0) == "error_passive"  # quiet: the fault ends, passive stands
    m.report("gyro", EMCY_ERROR_RESET, 8.0)
    assert m.state("gyro", 8.0) == "error_active"


def test_corrupt_fault_value_is_a_fraction():
    assert FaultSpec(at_s=0, node="gyro", kind="corrupt", value=0.25).value == 0.25
    with pytest.raises(ValueError, match="0..1"):
        FaultSpec(at_s=0, node="gyro", kind="corrupt", value=1.5)


# ---------------------------------------------------------------- world -> vehicle -> station
def _sil_nodes(scenario: str, steps: int):
    """SIL (hil/vehicle_sil.py: the same world, vehicle and link code): every NodeHealth the station
    would receive, with the vehicle's output of that step."""
    from drivers.link.loopback import free_port, unique_vehicle_id
    from hil.vehicle_sil import SilVehicle

    seen = []
    with SilVehicle(
        unique_vehicle_id("canerr"),
        f"tcp/127.0.0.1:{free_port()}",
        scenario=scenario,
        controllers="yaw=pi",
        station_mode=False,
        telemetry_hz=10.0,
    ) as sil:
        sil.link.tap = lambda kind, msg: seen.append(msg) if kind == "nodes" else None
        outs = []
        for _ in range(steps):
            outs.append(sil.step())
        transitions = list(sil.world.nodes["gyro"].can.transitions)
    return seen, outs, transitions


@pytest.fixture(scope="module")
def fault_can():
    return _sil_nodes("fault-can", 120)


def test_corrupt_gyro_cycles_passive_bus_off_then_fault_and_recovers_after_the_quiet_time(fault_can):
    _seen, outs, node_tr = fault_can
    period = 0.1
    can = [(o.step.t_s, o.can_states["gyro"], o.node_states["gyro"], o.safe.horizontal) for o in outs]

    def first(state, after=0.0):
        return next(t for t, s, _, _ in can if s == state and t > after - 1e-9)

    node_passive = next(t.t_s for t in node_tr if t.state == ERROR_PASSIVE)
    node_recovered = [t.t_s for t in node_tr if t.state == ERROR_ACTIVE]
    # the vehicle learns each state from the EMCY at the node's next transmission: <= 2 periods later
    assert 0 <= first("error_passive") - node_passive <= 2 * period + 1e-9
    assert 0 <= first("bus_off") - node_recovered[0] <= 2 * period + 1e-9
    t_fault = first(BUS_OFF_FAULT)
    assert 0 <= t_fault - node_recovered[1] <= 2 * period + 1e-9
    # while the fault stands: the gyro is `fault` and the horizontal thrust is zero (its safe action)
    during = [(s, h) for t, c, s, h in can if c == BUS_OFF_FAULT]
    assert during and all(s == "fault" and h == "zero" for s, h in during)
    # before it, error-passive and single bus-offs are warnings only: control goes on
    assert all(h == "control" for t, c, s, h in can if t < t_fault - 1e-9)
    # it ends quiet_s after the node's last report; then control resumes
    t_end = next(t for t, c, _, _ in can if t > t_fault and c != BUS_OFF_FAULT)
    last_report = max(t.t_s for t in node_tr if t.state in (ERROR_PASSIVE, ERROR_ACTIVE) and t.t_s < t_end)
    assert t_end - last_report == pytest.approx(RULE.quiet_s, abs=2 * period + 1e-9)
    assert [h for t, _, _, h in can if t >= t_end - 1e-9][:1] == ["control"]
    assert all(o.node_states["gyro"] != "lost" for o in outs)  # the node never fell silent


def test_the_station_shows_each_state_from_the_vehicle_s_telemetry(fault_can):
    from station.model import VehicleModel
    from station.widgets.nodes import NodesTable

    seen, _outs, _ = fault_can
    model, shown = VehicleModel("canerr"), []
    table = NodesTable()
    for msg in seen:
        model.apply("nodes", msg)
        row = next(r for r in model.node_rows() if r.name == "gyro")
        text = next(c for c in table.cells(model.node_rows()) if c[0] == "gyro")[2]
        if not shown or shown[-1] != (row.can_state, text):
            shown.append((row.can_state, text))
    states = [s for s, _ in shown]
    assert states[:5] == ["error_active", "error_passive", "bus_off", "error_passive", BUS_OFF_FAULT]
    texts = {}
    for state, text in shown:
        texts.setdefault(state, text)  # as each state first appears
    assert texts["error_active"] == "ok" and texts["error_passive"] == "ok passive"
    assert texts["bus_off"] == "ok bus-off 1" and texts[BUS_OFF_FAULT] == "fault BUS-OFF 2"
    assert states[-1] == "error_active" or states[-1] == "error_passive"


def test_healthy_scenario_reports_every_node_error_active_throughout():
    seen, outs, tr = _sil_nodes("sine-yaw-demo", 30)
    assert tr == []
    assert {n.can_state for msg in seen for n in msg.nodes} == {"error_active"}
    assert all(math.isfinite(o.setpoints_N[0]) for o in outs)


# ---------------------------------------------------------------- over the bus (lockstep)
@pytest.mark.timeout(180)
def test_over_the_bus_in_lockstep_the_vehicle_sees_the_same_can_states_as_in_process(fault_can):
    """The EMCY frames cross the real transport: `snorkel-hil world` + `snorkel-hil vehicle
    --health-json` in lockstep give, step for step, the CAN states and node states of SIL."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_bus_faults import run_case

    r = run_case("fault-can", timeout=150)
    bus = [(round(h["t"], 6), h["can"]["gyro"], h["states"]["gyro"], h["horizontal"]) for h in r["health"]]
    _seen, outs, _ = fault_can
    sil = [(round(o.step.t_s, 6), o.can_states["gyro"], o.node_states["gyro"], o.safe.horizontal) for o in outs]
    assert bus[: len(sil)] == sil
    assert BUS_OFF_FAULT in {c for _, c, _, _ in bus}
