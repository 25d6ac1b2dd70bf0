"""The station model shows only what the vehicle sent; link status from presence and telemetry age."""

from __future__ import annotations

import math

from drivers import proto
from station.link_client import summarize
from station.model import TELEMETRY_STALE_S, VehicleModel


def control(step: int, controller: str = "pi") -> proto.Control:
    return proto.Control(
        stamp_ns=step,
        sim_time_s=0.1 * step,
        step=step,
        dofs=[
            proto.DofControl(
                dof="yaw", controller=controller, reference_position=math.radians(10), measured_position=0.0
            )
        ],
    )


def test_rejected_command_changes_nothing() -> None:
    m = VehicleModel("v", clock=lambda: 0.0)
    m.apply("control", control(1))
    m.apply("mode", proto.Mode(mode="disarmed"))
    m.command_sent("select_controller(dof=yaw, controller=afsm)")
    m.command_done("select_controller(dof=yaw, controller=afsm)", False, "unknown controller", 1.0)
    assert m.controller_of("yaw") == "pi" and m.mode_view().mode == "disarmed"
    assert "REJECTED: unknown controller" in m.events[-1].text
    m.apply("control", control(2, "afsm"))
    assert m.controller_of("yaw") == "afsm"
    assert m.dof_view("yaw").reference == 10.0 or abs(m.dof_view("yaw").reference - 10.0) < 1e-9


def test_link_down_on_presence_loss_or_stale_telemetry() -> None:
    now = [0.0]
    m = VehicleModel("v", clock=lambda: now[0])
    assert not m.link_up()
    m.presence(True)
    m.apply("control", control(1))
    assert m.link_up()
    now[0] = TELEMETRY_STALE_S + 0.01
    assert not m.link_up()
    m.apply("control", control(2))
    assert m.link_up()
    m.presence(False)
    assert not m.link_up() and m.link_view().ever_up


def test_missed_step_fraction_from_step_gaps() -> None:
    m = VehicleModel("v", clock=lambda: 0.0)
    for s in (0, 10, 20, 40, 50):  # one of six samples (30) missing
        m.apply("control", control(s))
    assert abs(m.missed_step_fraction() - 1 / 6) < 1e-9


def test_summarize_names_kind_and_fields() -> None:
    cmd = proto.Command(set_reference=proto.SetReference(dof="yaw", preset="paper-5.2-square"))
    assert summarize(cmd) == "set_reference(dof=yaw, preset=paper-5.2-square)"
    assert summarize(proto.Command(arm=proto.Arm())) == "arm"
