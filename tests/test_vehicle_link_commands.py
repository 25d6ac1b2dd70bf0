"""The vehicle's link end (hil/vehicle_link.py) in-process, over real Zenoh sessions: every command
kind applied when valid and rejected with a reason (nothing changed) when not; InjectFault passed on
to a world (hil.faults.apply_fault_command behind drivers.link.fault_relay); the late-joiner
snapshot; BusStats from the FramePort."""

import math
import threading
import time
import tomllib

import pytest
from link_rig import wait_for

from drivers.can_codec import CanCodec
from drivers.link.commands import CommandClient
from drivers.link.config import LinkConfig, open_session
from drivers.link.fault_relay import FaultRelayServer
from drivers.link.loopback import free_port, unique_vehicle_id
from drivers.link.telemetry import TelemetrySubscriber
from drivers.proto import VehicleSnapshot
from drivers.proto import command_pb2 as C
from hil.faults import apply_fault_command
from hil.runner import Bench
from hil.vehicle_inputs import VehicleInputs
from hil.vehicle_link import VehicleLink, bench_config


class _Port:  # what VehicleLink reads of a FramePort
    def __init__(self):
        self.codec = CanCodec()
        self.received, self.sent = 0, 0

        class _Bad:
            def as_dict(self):
                return {"bad_dlc": 2, "unknown_id": 1}

        self.bad = _Bad()


@pytest.fixture
def rig():
    bench = Bench.load("sine-yaw-demo", "yaw=pi")
    vid = unique_vehicle_id("vlc")
    ep = f"tcp/127.0.0.1:{free_port()}"
    link = VehicleLink(
        vid,
        ep,
        True,
        10.0,
        bench.ctrl.control_period_s,
        scenario=bench.scenario.name,
        config=bench_config(bench),
        world_timeout_s=0.5,
    )
    link.port, link.transport = _Port(), "udp_multicast"
    link.session_endpoint = ep
    vehicle = bench.make_vehicle(VehicleInputs(), CanCodec())
    link.attach(vehicle)
    station = open_session(LinkConfig("station", vid, connect=(ep,)))
    cli = CommandClient(station, vid)
    state = {"k": 0}

    def step(n=1):
        for _ in range(n):
            k = state["k"]
            with link.lock:
                out = vehicle.step(k * bench.ctrl.control_period_s)
            link.port.received += 7
            link.port.sent += 5
            link.on_step(k, out, bench.n_steps, k * bench.ctrl.control_period_s)
            state["k"] = k + 1

    step(11)
    yield bench, link, vehicle, station, cli, step
    station.close()
    link.close()


def _send(cli, **kw):
    r = cli.send(C.Command(**kw), 3)
    return r.applied, r.reason


def _view(v):
    """Everything a command could change."""
    chans = {
        d: (
            ch.active,
            getattr(ch, "_pending_switch", None),
            ch.reference.spec,
            tuple(
                sorted(
                    (a, getattr(ctl, a))
                    for ctl in ch.controllers.values()
                    for a in ("kp", "ki", "lam", "eta", "B")
                    if hasattr(ctl, a)
                )
            ),
        )
        for d, ch in v.pilot.channels.items()
    }
    return (v.mode, v.mode_reason, chans)


REJECTS = [
    dict(select_controller=C.SelectController(dof="yaw", controller="bogus")),
    dict(select_controller=C.SelectController(dof="roll", controller="pi")),
    dict(set_reference=C.SetReference(dof="yaw", shape="zigzag", amplitude=0.1)),
    dict(set_reference=C.SetReference(dof="yaw", shape="sine", amplitude=5.0, frequency_hz=0.1)),
    dict(set_reference=C.SetReference(dof="yaw", shape="sine", amplitude=float("nan"))),
    dict(set_reference=C.SetReference(preset="no-such-preset")),
    dict(set_gain=C.SetGain(dof="yaw", name="Kp", value=-1.0)),
    dict(set_gain=C.SetGain(dof="yaw", name="nope", value=1.0)),
    dict(set_gain=C.SetGain(dof="yaw", name="Kp", value=float("inf"))),
    dict(start_scenario=C.StartScenario(name="no-such-scenario")),
    dict(start_scenario=C.StartScenario(name="../../etc/passwd")),
    dict(start_scenario=C.StartScenario(name="paper-5.1-square:yaw=bogus")),
    dict(marker=C.Marker(text="")),
    dict(marker=C.Marker(text="x" * 201)),
    dict(inject_fault=C.InjectFault(node="radar", kind="silence")),
    dict(inject_fault=C.InjectFault(node="gyro", kind="melt")),
    dict(inject_fault=C.InjectFault(node="gyro", kind="bias", value=float("nan"))),
    dict(inject_fault=C.InjectFault(node="gyro", kind="bias", value=0.1, duration_s=-1)),
    dict(inject_fault=C.InjectFault(node="gyro", kind="prop_dead")),
    dict(inject_fault=C.InjectFault(node="gyro", kind="noise", value=0.0)),
]


def _reject_id(kw) -> str:
    return next(iter(kw)) + ":" + str(next(iter(kw.values()))).replace("\n", " ")[:40]


@pytest.mark.parametrize("kw", REJECTS, ids=_reject_id)
def test_invalid_commands_are_rejected_and_change_nothing(rig, kw):
    _b, _link, vehicle, _s, cli, _step = rig
    before = _view(vehicle)
    applied, reason = _send(cli, **kw)
    assert applied is False and reason
    assert _view(vehicle) == before


def test_every_valid_command_kind_is_applied(rig):
    bench, link, vehicle, station, cli, step = rig
    events = []
    sub = TelemetrySubscriber(station, link.vehicle_id, "events", lambda m: events.append(m.text))
    time.sleep(0.3)
    assert _send(cli, arm=C.Arm())[0] and vehicle.mode == "armed"
    assert _send(cli, select_controller=C.SelectController(dof="yaw", controller="afsm"))[0]
    step(1)
    assert vehicle.pilot.channels["yaw"].active == "afsm"
    ok, note = _send(cli, set_reference=C.SetReference(dof="yaw", shape="sine", amplitude=0.1, frequency_hz=0.05))
    assert ok and vehicle.pilot.channels["yaw"].reference.spec.shape == "sine"
    assert _send(cli, set_reference=C.SetReference(preset="depth-square"))[0]
    assert vehicle.pilot.channels["heave"].reference.spec.shape == "square"
    ok, note = _send(cli, set_gain=C.SetGain(dof="yaw", name="lambda", value=0.7))
    assert ok, note
    ctl = vehicle.pilot.channels["yaw"].controllers["afsm"]
    assert ctl.lam == 0.7
    t_scenario = vehicle.scenario_time_s  # the references' clock: it stood still while disarmed
    ok, note = _send(cli, start_scenario=C.StartScenario(name="paper-5.2-square:yaw=sm"))
    assert ok, note
    step(1)
    ch = vehicle.pilot.channels["yaw"]
    assert ch.active == "sm" and ch.reference.spec.kind == "position" and ch.reference.spec.shape == "square"
    assert ch.reference.spec.start_s == pytest.approx(t_scenario)
    assert 0.0 < t_scenario < 11 * bench.ctrl.control_period_s  # 11 steps disarmed, then armed
    assert link.scenario == "paper-5.2-square"
    ok, note = _send(cli, stop_scenario=C.StopScenario())
    assert ok, note
    assert all(c.reference.spec.shape == "constant" for c in vehicle.pilot.channels.values())
    assert link.scenario == ""
    ok, note = _send(cli, marker=C.Marker(text="operator: gust now"))
    assert ok
    assert wait_for(lambda: any("MARKER: operator: gust now" in e for e in events), 2)
    assert _send(cli, disarm=C.Disarm())[0] and vehicle.mode == "disarmed"
    assert _send(cli, emergency_stop=C.EmergencyStop())[0] and vehicle.mode == "disarmed"
    assert _send(cli, rearm=C.Rearm())[0] and vehicle.mode == "armed"
    sub.close()


def test_inject_fault_is_applied_only_by_the_world(rig):
    bench, link, _vehicle, station, cli, _step = rig
    f = C.InjectFault(node="gyro", kind="bias", value=0.2, duration_s=0.3)
    ok, reason = _send(cli, inject_fault=f)
    assert ok is False and "world did not answer" in reason  # no world on the link
    world = bench.make_world(CanCodec())
    world.start()
    world_session = open_session(LinkConfig("station", link.vehicle_id, connect=(link.session_endpoint,)))
    srv = FaultRelayServer(world_session, link.vehicle_id, lambda m: apply_fault_command(world, m, wait_s=0.5))
    stop = threading.Event()

    def loop():  # the world's own loop: steps, applying faults at its control instants
        while not stop.is_set():
            world.apply_setpoints({}, world.t_s)
            world.advance()
            time.sleep(0.01)

    th = threading.Thread(target=loop)
    th.start()
    try:
        time.sleep(0.3)
        ok, reason = _send(cli, inject_fault=f)
        assert ok, reason
        assert "applied by the world" in reason
        assert world.nodes["gyro"].faults.bias == 0.2
        assert wait_for(lambda: world.nodes["gyro"].faults.bias == 0.0, 3)  # ended after duration_s
        # world-side validation is the same: the world rejects what the vehicle would
        ok, reason = apply_fault_command(world, C.InjectFault(node="dvl", kind="prop_stuck"), wait_s=0.1)
        assert not ok and "thruster" in reason
    finally:
        stop.set()
        th.join()
        srv.close()
        world_session.close()
    # a world that does not step does not apply: rejected, and nothing left queued
    ok, reason = apply_fault_command(world, C.InjectFault(node="gyro", kind="stuck"), wait_s=0.2)
    assert not ok and "did not apply" in reason and not world.faults._pending


def test_late_joiner_snapshot_has_config_and_state(rig):
    _bench, link, vehicle, station, cli, step = rig
    assert _send(cli, select_controller=C.SelectController(dof="yaw", controller="afsm"))[0]
    assert _send(cli, set_gain=C.SetGain(dof="heave", name="Kp", value=3.5))[0]
    step(10)  # one BusStats per second of control
    replies = list(station.get(f"snorkel/{link.vehicle_id}/config", timeout=3))
    assert replies and replies[0].ok is not None
    snap = VehicleSnapshot.FromString(replies[0].ok.payload.to_bytes())
    assert snap.vehicle_id == link.vehicle_id
    cfg = tomllib.loads(snap.config_toml)
    assert cfg["scenario"]["name"] == "sine-yaw-demo" and cfg["controllers"]["yaw"] == "pi"
    assert cfg["controllers_config"]["control_period_s"] == pytest.approx(0.1)
    assert cfg["live"]["yaw"]["controller"] == "afsm" and cfg["live"]["heave"]["gains"]["Kp"] == 3.5
    assert cfg["link"]["failsafe_s"] == 1.0
    assert snap.mode.mode == "disarmed" and snap.mode.scenario == "sine-yaw-demo"
    assert snap.control.step == 20 and {d.dof for d in snap.control.dofs} == {"surge", "heave", "yaw"}
    assert [t.name for t in snap.thrusters.thrusters] == ["port", "stbd", "vfwd", "vaft"]
    assert len(snap.nodes.nodes) == 8
    assert snap.state.stamp_ns > 0
    assert (snap.bus.frames_rx, snap.bus.frames_tx) == (7 * 21, 5 * 21)  # BusStats of step 20
    assert snap.bus.transport == "udp_multicast" and snap.bus.bad_frames_by_kind["bad_dlc"] == 2
    assert snap.bus.bus_load_percent > 0 and math.isfinite(snap.bus.bus_load_percent)


def test_failsafe_surface_sets_the_depth_reference_to_the_surface():
    bench = Bench.load("sine-yaw-demo", "yaw=pi")
    v = bench.make_vehicle(VehicleInputs(), CanCodec())
    v.failsafe_action = "surface"
    v.set_mode("failsafe", "test")
    spec = v.pilot.channels["heave"].reference.spec
    assert (spec.kind, spec.shape, spec.offset) == ("position", "constant", 0.0)
    out = v.step(0.0)
    assert out.setpoints_N[0] == out.setpoints_N[1] == 0.0
