"""Telemetry messages of one control step, built from the vehicle's own state (pure: no I/O).

One builder for the Zenoh link (hil/vehicle_link.py) and the in-process log (hil/run_log.py),
so the two can never drift apart."""

from __future__ import annotations

from typing import Any

from drivers.proto import telemetry_pb2 as T
from hil.config import DOFS
from hil.thrusters import DOF_THRUSTERS, NAMES


def vehicle_messages(
    vehicle: Any, out: Any, k: int, n_steps: int, sim_time_s: float, stamp: int, scenario: str
) -> list[tuple[str, Any]]:
    """(kind, message) pairs of one control step: control, state, thrusters, nodes, mode."""
    v = vehicle
    cs = out.step
    ctl = T.Control(stamp_ns=stamp, sim_time_s=sim_time_s, step=k)
    alloc = v.pilot.alloc
    applied = dict(zip(DOFS, alloc.forces(out.setpoints_N)))  # after limits and mode
    # SAT (docs/station.md): a thruster at its limit in what goes on the bus, after limits and mode
    # (never while disarmed: every setpoint is then 0); a DOF is saturated while one of its thrusters is
    at_limit = alloc.saturated(out.setpoints_N)
    for d in DOFS:
        ch = v.pilot.channels[d]
        o, r = cs.outputs[d], cs.refs[d]
        ctl.dofs.add(
            dof=d,
            controller=ch.active,
            reference_kind=ch.reference.spec.kind,
            reference_position=r.x_d,
            reference_velocity=r.v_d,
            reference_acceleration=r.a_d,
            measured_position=cs.positions[d],
            measured_velocity=cs.velocities[d],
            position_error=cs.positions[d] - r.x_d,
            velocity_error=cs.velocities[d] - r.v_d,
            sliding_surface=o.s,
            tau_demand=cs.tau_si[d],
            tau_applied=applied[d],
            saturated=any(at_limit[i] for i in DOF_THRUSTERS[d]),
            f_hat=o.f_hat,
            g_hat=o.g_hat,
            theta_f_norm=o.theta_f_norm,
            theta_g_norm=o.theta_g_norm,
        )
    s = v.inputs.sensors
    state = T.VehicleState(
        stamp_ns=stamp,
        sim_time_s=sim_time_s,
        u_m_s=s.surge_m_s,
        v_m_s=s.sway_m_s,
        w_m_s=s.heave_velocity_m_s,
        r_rad_s=s.yaw_rate_rad_s,
        depth_m=s.depth_m,
        heading_rad=s.heading_rad,
        yaw_unwrapped_rad=cs.positions["yaw"],
    )
    # thrust_setpoint_N: this step's command (the log's contract, station/log_metrics.py); the node's
    # prop speeds beside it are its last status, which answers the command of the step before
    th = T.Thrusters(stamp_ns=stamp, sim_time_s=sim_time_s)
    for i, n in enumerate(NAMES):
        st = v.inputs.thrusters[i]
        th.thrusters.add(
            name=n,
            thrust_setpoint_N=out.setpoints_N[i],
            prop_speed_rad_s=st.prop_speed_rad_s,
            prop_speed_setpoint_rad_s=st.prop_speed_setpoint_rad_s,
            current_A=st.current_A,
            saturated=at_limit[i],
            fault_bits=st.fault_bits,
        )
    nh = T.NodeHealth(stamp_ns=stamp, sim_time_s=sim_time_s)
    now = v.health_now_s  # the clock the heartbeats were stamped on (simulated in lockstep, wall otherwise)
    for n, state_name in out.node_states.items():
        last = v.inputs.last_heartbeat_s.get(n)
        # never heard: the age since the vehicle started (it only grows), not a negative marker
        age = now - last if last is not None else now
        nh.nodes.add(
            name=n,
            node_id=v.node_ids.get(n, 0),
            state=state_name,
            heartbeat_age_s=max(0.0, age),
            can_state=(out.can_states or {}).get(n, "error_active"),
            bus_offs=v.can.bus_offs(n),
        )
    mode = T.Mode(
        stamp_ns=stamp,
        sim_time_s=sim_time_s,
        mode=v.mode,
        reason=v.mode_reason,
        scenario=scenario,
        scenario_progress=min(1.0, (k + 1) / n_steps),
        failsafe_action=v.failsafe_action,
    )
    return [("control", ctl), ("state", state), ("thrusters", th), ("nodes", nh), ("mode", mode)]
