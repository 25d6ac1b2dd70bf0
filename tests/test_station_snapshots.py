"""Snapshot tests of the station's main screen, from the real vehicle software in the loop.

``hil.vehicle_sil.SilVehicle`` (world in the vehicle's process, fixed seed) is stepped by the
test; every message its ``VehicleLink`` publishes is fed to the station's model in order, on
an injected clock (the vehicle's stamps from a fixed wall clock, the model's monotonic clock at
the simulated time), so the screen is the same at every run and is what the vehicle said.
Commands go through the link's own handler (the code the Zenoh command server calls), and
their replies into the event panel as the link client would post them.
"""

from __future__ import annotations

import pytest

from drivers import proto
from drivers.link.loopback import free_port, unique_vehicle_id
from hil.vehicle_sil import SilVehicle
from station.app import StationApp
from station.link_client import summarize
from station.model import VehicleDescription, VehicleModel

SIZE = (160, 48)
WALL0_S = 1_700_000_000.0


def sil_model(state: str) -> VehicleModel:
    """disarmed (3 s after start) / armed (yaw AFSM on the paper-5.2 square for 30 s, the gyro
    silenced for its last 1.5 s) / link-lost (as armed, then the presence token gone and the
    telemetry 2.5 s old)."""
    clock = [0.0]
    model = VehicleModel("demo", clock=lambda: clock[0], wall=lambda: WALL0_S + clock[0])
    model.endpoint = "tcp/127.0.0.1:7448"
    with SilVehicle(
        unique_vehicle_id("snap"), f"tcp/127.0.0.1:{free_port()}", scenario="paper-5.2-square", seed=1
    ) as sil:
        period = sil.period_s
        sil.link.wall_ns = lambda: int((WALL0_S + sil.k * period) * 1e9)
        sil.link.tap = lambda kind, msg: model.apply(kind, msg, clock[0])
        model.presence(True)
        model.describe(VehicleDescription.from_config(_config(sil)))

        def step(n: int) -> None:
            for _ in range(n):
                sil.step()
                clock[0] = sil.k * period

        def command(n: int, **kind) -> None:
            cmd = proto.Command(id=f"snap-{n}", **kind)
            summary = summarize(cmd)
            model.command_sent(summary)
            applied, reason = sil.link._handle(cmd)
            model.command_done(summary, applied, reason, 3.0)

        step(30)
        if state != "disarmed":
            command(1, arm=proto.Arm())
            command(2, select_controller=proto.SelectController(dof="yaw", controller="afsm"))
            step(285)
            # the world applies it at its next instant: the fault goes in through the world's own entry point
            from hil.faults import apply_fault_command

            apply_fault_command(sil.world, proto.InjectFault(node="gyro", kind="silence", duration_s=10))
            step(15)
        model.set_recording(
            state != "disarmed", "logs/station-demo-20231114-221320.mcap" if state != "disarmed" else ""
        )
    if state == "link-lost":
        model.presence(False)
        clock[0] += 2.5
    return model


def _config(sil: SilVehicle) -> dict:
    import tomllib

    return tomllib.loads(sil.link.config_toml())


@pytest.mark.parametrize("state", ["disarmed", "armed", "link-lost"])
def test_main_screen(snap_compare, state: str) -> None:
    app = StationApp("demo", model=sil_model(state))

    async def settle(pilot) -> None:
        await pilot.pause(0.3)

    assert snap_compare(app, terminal_size=SIZE, run_before=settle)


def test_sil_screen_data_is_the_vehicles_and_deterministic() -> None:
    """The snapshot data is reproducible, and what the vehicle said: DBC node ids, ages >= 0,
    held references while disarmed, the gyro silenced -> not ok."""
    a, b = sil_model("armed"), sil_model("armed")
    assert [e.text for e in a.events] == [e.text for e in b.events]
    assert a.control.SerializeToString() == b.control.SerializeToString()
    rows = {r.name: r for r in a.node_rows()}
    assert sorted(r.node_id for r in rows.values()) == list(range(1, 9))
    assert all(r.heartbeat_age_s >= 0 for r in rows.values())
    assert rows["gyro"].state in ("stale", "lost") and rows["gyro"].heartbeat_age_s >= 1.0
    d = sil_model("disarmed")
    assert all(abs(c.position_error) < 1e-12 and not c.saturated for c in d.control.dofs)


def test_thruster_node_speeds_answer_the_command_one_control_period_before() -> None:
    """What the thrusters table says (docs/station.md): `cmd N` is this step's command, the node's
    demanded speed beside it its last status, which answers the command of the step before: the node's
    law applied to the previous row's thrust gives it (up to the DBC's quantisation), also at the arm
    and while the depth controller alternates signs (paper-5.3: "0 rad/s beside 1.71 N")."""
    rows = []
    with SilVehicle(
        unique_vehicle_id("rows"), f"tcp/127.0.0.1:{free_port()}", scenario="paper-5.3-square", seed=1
    ) as sil:
        sil.link.tap = lambda kind, msg: rows.append(list(msg.thrusters)) if kind == "thrusters" else None
        sil.step(10)
        assert sil.link._handle(proto.Command(id="rows-arm", arm=proto.Arm()))[0]
        sil.step(200)
        law = sil.vehicle.pilot.alloc.speed_setpoint
    pairs = [(a, b) for prev, now in zip(rows, rows[1:]) for a, b in zip(prev, now) if abs(a.thrust_setpoint_N) > 0.5]
    assert len(pairs) > 100
    answered = max(abs(law(a.thrust_setpoint_N) - b.prop_speed_setpoint_rad_s) for a, b in pairs)
    same_row = max(abs(law(b.thrust_setpoint_N) - b.prop_speed_setpoint_rad_s) for a, b in pairs)
    assert answered < 5.0, answered  # quantisation only
    assert same_row > 50.0, same_row  # not the same instant: the table must say which is which
