"""The vehicle's end of the Zenoh link: telemetry out, operator commands in, presence, failsafe.

I/O edge only: builds protobuf messages from VehicleOutput, applies commands through
hil.operator under the control-loop lock. Failsafe (issue 4): when the station has been absent
for longer than `failsafe_s` while armed, the vehicle enters failsafe and stays there after the
link returns until the operator re-arms. Without a station (headless) failsafe is off.
"""
from __future__ import annotations

import threading
import time

from drivers.link import keys
from drivers.link.commands import CommandServer
from drivers.link.config import LinkConfig, open_session
from drivers.link.presence import PresenceWatcher, declare_presence
from drivers.link.telemetry import TelemetryPublisher
from drivers.proto import events_pb2 as E
from drivers.proto import telemetry_pb2 as T
from hil import operator
from hil.config import DOFS
from hil.thrusters import NAMES


class VehicleLink:
    def __init__(self, vehicle_id: str, listen: str, station_mode: bool, telemetry_hz: float,
                 control_period_s: float, failsafe_s: float = 1.0, security=None, scenario: str = "",
                 failsafe_action: str = "hold_depth"):
        self.vehicle_id = vehicle_id
        self.lock = threading.RLock()
        self.vehicle = None
        self.station_mode = station_mode
        self.failsafe_s = failsafe_s
        self.failsafe_action = failsafe_action
        self.scenario = scenario
        self.session = open_session(LinkConfig("vehicle", vehicle_id, listen=(listen,), security=security))
        self.pub = TelemetryPublisher(self.session, vehicle_id)
        self.token = declare_presence(self.session, vehicle_id, "vehicle")
        self.station = PresenceWatcher(self.session, vehicle_id, "station")
        self.server = CommandServer(self.session, vehicle_id, self._handle)
        self.every = max(1, round(1.0 / (telemetry_hz * control_period_s)))
        self._station_lost_at: float | None = None
        self.events: list[str] = []

    # -- commands ----------------------------------------------------------------------------
    def _handle(self, cmd) -> tuple[bool, str]:
        kind = cmd.WhichOneof("kind")
        if kind is None:
            return False, "command has no kind"
        with self.lock:
            if self.vehicle is None:
                return False, "vehicle not running yet (waiting for the first CAN step)"
            fields = {f.name: v for f, v in getattr(cmd, kind).ListFields()}
            try:
                note = operator.apply(self.vehicle, kind, fields)
            except operator.Rejected as err:
                return False, str(err)
            except (ValueError, TypeError) as err:
                return False, f"invalid {kind}: {err}"
        self._event(f"command {cmd.id} {kind}: {note}")
        return True, note

    def _event(self, text: str) -> None:
        self.events.append(text)
        self.pub.put("events", E.Event(stamp_ns=time.time_ns(), source="vehicle", severity="info", text=text))

    # -- per control step ----------------------------------------------------------------
    def attach(self, vehicle) -> None:
        with self.lock:
            self.vehicle = vehicle
            vehicle.failsafe_action = self.failsafe_action
            vehicle.set_mode("disarmed" if self.station_mode else "armed",
                             "waiting for the operator" if self.station_mode else "headless run")

    def on_step(self, k: int, out, n_steps: int, sim_time_s: float) -> None:
        v = self.vehicle
        if self.station_mode:
            now = time.monotonic()
            if self.station.present:
                self._station_lost_at = None
            elif self._station_lost_at is None:
                self._station_lost_at = now
            elif v.mode == "armed" and now - self._station_lost_at > self.failsafe_s:
                with self.lock:
                    v.set_mode("failsafe", f"station link lost for more than {self.failsafe_s:g} s")
                self._event(f"FAILSAFE: {v.mode_reason}; action {v.failsafe_action}")
        if k % self.every:
            return
        stamp = time.time_ns()
        cs = out.step
        ctl = T.Control(stamp_ns=stamp, sim_time_s=sim_time_s, step=k)
        applied = dict(zip(DOFS, v.pilot.alloc.forces(out.setpoints_N)))  # after limits and mode (0 disarmed)
        for d in DOFS:
            ch = v.pilot.channels[d]
            o, r = cs.outputs[d], cs.refs[d]
            ctl.dofs.add(dof=d, controller=ch.active, reference_position=r.x_d, reference_velocity=r.v_d,
                         reference_acceleration=r.a_d, measured_position=cs.positions[d],
                         measured_velocity=cs.velocities[d], position_error=cs.positions[d] - r.x_d,
                         velocity_error=cs.velocities[d] - r.v_d, sliding_surface=o.s, tau_demand=cs.tau_si[d],
                         tau_applied=applied[d],
                         saturated=any(abs(x) >= v.pilot.alloc.thrust_max_N - 1e-6 for x in cs.demand_N),
                         f_hat=o.f_hat, g_hat=o.g_hat, theta_f_norm=o.theta_f_norm, theta_g_norm=o.theta_g_norm)
        self.pub.put("control", ctl)
        s = v.inputs.sensors
        self.pub.put("state", T.VehicleState(stamp_ns=stamp, sim_time_s=sim_time_s, u_m_s=s.surge_m_s,
                                             v_m_s=s.sway_m_s, w_m_s=s.heave_velocity_m_s, r_rad_s=s.yaw_rate_rad_s,
                                             depth_m=s.depth_m, heading_rad=s.heading_rad,
                                             yaw_unwrapped_rad=cs.positions["yaw"]))
        th = T.Thrusters(stamp_ns=stamp, sim_time_s=sim_time_s)
        for i, n in enumerate(NAMES):
            st = v.inputs.thrusters[i]
            th.thrusters.add(name=n, thrust_setpoint_N=out.setpoints_N[i], prop_speed_rad_s=st.prop_speed_rad_s,
                             prop_speed_setpoint_rad_s=st.prop_speed_setpoint_rad_s, current_A=st.current_A,
                             saturated=abs(cs.demand_N[i]) > v.pilot.alloc.thrust_max_N, fault_bits=st.fault_bits)
        self.pub.put("thrusters", th)
        nh = T.NodeHealth(stamp_ns=stamp, sim_time_s=sim_time_s)
        for n, state in out.node_states.items():
            last = v.inputs.last_heartbeat_s.get(n)
            nh.nodes.add(name=n, state=state, heartbeat_age_s=(sim_time_s - last) if last is not None else -1.0)
        self.pub.put("nodes", nh)
        self.pub.put("mode", T.Mode(stamp_ns=stamp, sim_time_s=sim_time_s, mode=v.mode, reason=v.mode_reason,
                                    scenario=self.scenario, scenario_progress=min(1.0, (k + 1) / n_steps),
                                    failsafe_action=v.failsafe_action))

    def close(self) -> None:
        for c in (self.server, self.station, self.pub):
            try:
                c.close()
            except Exception:  # noqa: BLE001 - closing on the way out
                pass
        try:
            self.token.undeclare()
        except Exception:  # noqa: BLE001
            pass
        self.session.close()


__all__ = ["VehicleLink", "keys"]
