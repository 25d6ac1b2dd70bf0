"""Receive-side CAN errors (issue 14): the `corrupt_rx` fault makes a board fail the receive checks
of a fraction of the frames it sees (drivers/can_errors.py CanController.receive, hil/world.py): its
REC climbs to error-passive, never bus-off; a thruster drops its bad setpoints (so its watchdog
zeroes the propeller); the counters decay with good frames after the fault; the vehicle shows the
state from the board's EMCY (configs/scenarios/fault-can-rx.toml)."""

from __future__ import annotations

import pytest

from drivers.can_codec import CanCodec
from drivers.can_errors import EMCY_ERROR_PASSIVE, EMCY_ERROR_RESET, ERROR_ACTIVE, ERROR_PASSIVE, controller_for
from drivers.nodes import FAULT_TIMEOUT, NodeFaults
from hil.config import FaultSpec
from hil.runner import Bench

CODEC = CanCodec()


def test_every_frame_received_with_an_error_makes_a_node_passive_at_the_128th_and_never_bus_off():
    c = controller_for("thruster_port", CODEC)
    took = c.receive(0.1, 127, 1.0)
    assert not any(took) and c.state == ERROR_ACTIVE and c.counters.rec == 127
    assert c.receive(0.2, 1, 1.0) == [False] and c.state == ERROR_PASSIVE
    c.receive(0.3, 1000, 1.0)
    assert (c.counters.rec, c.counters.tec, c.state) == (1128, 0, ERROR_PASSIVE)  # REC never means bus-off
    assert c.receive(0.4, 1, 0.0) == [True] and (c.counters.rec, c.state) == (119, ERROR_ACTIVE)
    assert [(t.t_s, t.state, t.rec) for t in c.transitions] == [(0.2, ERROR_PASSIVE, 128), (0.4, ERROR_ACTIVE, 119)]
    # both changes are reported at the next transmission, in order
    sent = c.transmit(0.5, [("THR_STATUS_PORT", {})])
    assert [int(s["error_code"]) for n, s in sent if n == "EMCY_THRUSTER_PORT"] == [
        EMCY_ERROR_PASSIVE,
        EMCY_ERROR_RESET,
    ]


def test_half_the_frames_received_with_errors_never_lets_the_rec_grow():
    c = controller_for("gyro", CODEC)
    took = c.receive(0.0, 1000, 0.5)
    assert sum(took) == 500 and took[:4] == [True, False, True, False]  # evenly spread, deterministic
    assert c.counters.rec <= 1 and c.state == ERROR_ACTIVE and not c.transitions


def test_corrupt_rx_value_is_a_fraction():
    f = NodeFaults()
    f.apply("corrupt_rx", 0.0)
    assert f.corrupt_rx == 1.0  # 0 = every frame, as for `corrupt`
    with pytest.raises(ValueError, match="0..1"):
        FaultSpec(at_s=0, node="thruster_port", kind="corrupt_rx", value=1.5)


def test_world_port_thruster_with_receive_errors_goes_passive_drops_setpoints_and_recovers():
    bench = Bench.load("fault-can-rx", "yaw=pi")
    world = bench.make_world(CODEC)
    spec = bench.scenario.faults[0]
    own = set(CODEC.messages_sent_by("thruster_port"))
    frames = world.start()
    seen_since_fault = 0  # frames the port board received from the fault on (counted here, from the bus's view)
    predicted_passive = None
    log = []
    while world.t_s < spec.at_s + spec.duration_s + 1.0:
        t = world.t_s
        setpoints = {0: 20.0, 1: -15.0, 2: 10.0, 3: 5.0}
        if t >= spec.at_s - 1e-9 and t < spec.at_s + spec.duration_s - 1e-9:
            seen_since_fault += len(setpoints)
            if predicted_passive is None and seen_since_fault >= 128:
                predicted_passive = t
        world.apply_setpoints(setpoints, t)
        frames = world.advance()
        t1 = world.t_s
        if t1 >= spec.at_s - 1e-9 and t1 < spec.at_s + spec.duration_s - 1e-9:
            seen_since_fault += sum(1 for n, _ in frames if n not in own)
            if predicted_passive is None and seen_since_fault >= 128:
                predicted_passive = t1
        status = next(s for n, s in frames if n == "THR_STATUS_PORT")
        emcy = [int(s["error_code"]) for n, s in frames if n == "EMCY_THRUSTER_PORT"]
        log.append((round(t1, 3), int(status["fault_bits"]), status["prop_speed_setpoint_rad_s"], emcy))
    port = world.nodes["thruster_port"].can
    passive = [t for t in port.transitions if t.state == ERROR_PASSIVE]
    active = [t for t in port.transitions if t.state == ERROR_ACTIVE]
    assert len(passive) == 1 and passive[0].rec == 128 and passive[0].t_s == pytest.approx(predicted_passive)
    assert port.counters.tec == 0 and port.bus_offs == 0
    # the first good frame after the fault sets REC back to 119: error-active again, then it decays to 0
    assert len(active) == 1 and active[0].rec == 119 and active[0].t_s == pytest.approx(spec.at_s + spec.duration_s)
    assert port.counters.rec == 0
    # every setpoint dropped during the fault: the watchdog (0.3 s) zeroes the port propeller; then it runs again
    timeout = bench.thrusters.model.setpoint_timeout_s
    during = [
        (t, bits, sp) for t, bits, sp, _ in log if spec.at_s + timeout + 0.1 - 1e-9 <= t <= spec.at_s + spec.duration_s
    ]
    assert during and all(bits & FAULT_TIMEOUT and sp == 0.0 for _, bits, sp in during)
    before = [bits for t, bits, _, _ in log if t <= spec.at_s + timeout - 1e-9]
    after = [(bits, sp) for t, bits, sp, _ in log if t >= spec.at_s + spec.duration_s + 0.2 - 1e-9]
    assert (
        not any(b & FAULT_TIMEOUT for b in before)
        and after
        and all(not b & FAULT_TIMEOUT and sp != 0 for b, sp in after)
    )
    # the other thrusters kept their setpoints throughout
    assert not any(world.nodes[n].timed_out for n in ("thruster_stbd", "thruster_vfwd", "thruster_vaft"))
    # EMCY: 0x8120 with the first frame after passive, 0x0000 after the recovery
    codes = [(t, c) for t, _, _, emcy in log for c in emcy]
    assert [c for _, c in codes] == [EMCY_ERROR_PASSIVE, EMCY_ERROR_RESET]
    assert codes[0][0] - passive[0].t_s <= bench.ctrl.control_period_s + 1e-9


def _sil_port_states(steps: int = 50) -> tuple[list, list]:
    from drivers.link.loopback import free_port, unique_vehicle_id
    from hil.vehicle_sil import SilVehicle

    with SilVehicle(
        unique_vehicle_id("canrx"),
        f"tcp/127.0.0.1:{free_port()}",
        scenario="fault-can-rx",
        controllers="yaw=pi",
        station_mode=False,
        telemetry_hz=10.0,
    ) as sil:
        outs = [sil.step() for _ in range(steps)]
        node_tr = list(sil.world.nodes["thruster_port"].can.transitions)
    return outs, node_tr


def test_the_vehicle_shows_the_port_thruster_error_passive_from_its_emcy_and_active_again_after():
    outs, node_tr = _sil_port_states()
    states = [(o.step.t_s, o.can_states["thruster_port"], o.node_states["thruster_port"]) for o in outs]
    t_passive = next(t for t, c, _ in states if c == "error_passive")
    t_active = next(t for t, c, _ in states if t > t_passive and c == "error_active")
    # the vehicle learns each from the EMCY at the board's next transmission: <= 2 periods later
    assert 0 <= t_passive - node_tr[0].t_s <= 0.2 + 1e-9
    assert 0 <= t_active - node_tr[1].t_s <= 0.2 + 1e-9
    assert all(s != "lost" for _, _, s in states)  # its frames kept coming: it never looks silent


def test_over_the_bus_in_lockstep_the_vehicle_sees_the_same_port_can_states_as_in_process():
    """The EMCY frames cross the real transport (`snorkel-hil world` + `vehicle --health-json` in
    lockstep): step for step the CAN and node states of the port board equal SIL's."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_bus_faults import run_case

    r = run_case("fault-can-rx", timeout=150)
    bus = [(round(h["t"], 6), h["can"]["thruster_port"], h["states"]["thruster_port"]) for h in r["health"]]
    outs, _ = _sil_port_states(60)
    sil = [(round(o.step.t_s, 6), o.can_states["thruster_port"], o.node_states["thruster_port"]) for o in outs]
    assert bus[: len(sil)] == sil
    assert {c for _, c, _ in bus} == {"error_active", "error_passive"}
