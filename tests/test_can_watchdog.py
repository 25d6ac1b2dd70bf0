"""Thruster setpoint watchdog (drivers/nodes.py ThrusterNode, hil/world.py World.advance), in-process.

The node's timeout is checked at the plant's 10 ms sub-steps: with the last setpoint at t = 0 and
setpoint_timeout_s = 0.3 s, every thruster's speed command is zero from the sub-step starting at
0.31 s (the first one past the timeout), and the status frame at t = 0.4 s (the next one) reports
the zero setpoint with the timeout bit; the one at 0.3 s still reports the setpoint.
"""

from __future__ import annotations

import pytest

from drivers.can_codec import CanCodec
from drivers.nodes import FAULT_TIMEOUT
from hil import world as W
from hil.runner import Bench


def _world():
    bench = Bench.load("paper-5.1-square", "yaw=afsm")
    return bench, bench.make_world(CanCodec())


def test_watchdog_fires_at_the_first_substep_past_the_timeout(monkeypatch):
    bench, world = _world()
    timeout = bench.thrusters.model.setpoint_timeout_s
    assert timeout == pytest.approx(0.3)
    calls: list[tuple[float, tuple]] = []
    real = W.integrate
    t = [0.0]

    def spy(p, s, om, omega_cmd, dt, n, dist):  # the kernel runs n sub-steps at one command
        for _ in range(n):
            calls.append((round(t[0], 6), tuple(omega_cmd)))
            t[0] += dt
        return real(p, s, om, omega_cmd, dt, n, dist)

    monkeypatch.setattr(W, "integrate", spy)
    world.start()
    world.apply_setpoints({0: 20.0, 1: -15.0, 2: 10.0, 3: 5.0}, 0.0)  # then the controller freezes
    status = {}
    for k in range(1, 7):
        for name, sig in world.advance():
            if name.startswith("THR_STATUS_"):
                status[(k, name)] = sig
    first_zero = next(ts for ts, cmd in calls if cmd == (0.0, 0.0, 0.0, 0.0))
    assert first_zero == pytest.approx(timeout + world.dt)
    assert all(all(c != 0.0 for c in cmd) for ts, cmd in calls if ts < timeout + world.dt - 1e-9)
    for n in ("PORT", "STBD", "VFWD", "VAFT"):
        s3, s4 = status[(3, f"THR_STATUS_{n}")], status[(4, f"THR_STATUS_{n}")]
        assert s3["prop_speed_setpoint_rad_s"] != 0.0 and not int(s3["fault_bits"]) & FAULT_TIMEOUT
        assert s4["prop_speed_setpoint_rad_s"] == 0.0 and int(s4["fault_bits"]) & FAULT_TIMEOUT


def test_healthy_setpoints_never_time_out():
    _bench, world = _world()
    world.start()
    for _ in range(50):
        world.apply_setpoints({i: 10.0 for i in range(4)}, world.t_s)
        world.advance()
        assert not any(n.timed_out for n in world.thruster_nodes)
