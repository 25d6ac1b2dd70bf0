"""The vehicle's software as one object: CAN inputs -> node health -> autopilot -> setpoints.

Runs identically in-process, in lockstep and in real time; the caller supplies decoded frames,
the clock (simulated in lockstep, wall in real time) and sends the setpoints. Never imports
the plant (tests/test_bus_*.py checks the import graph).
"""

from __future__ import annotations

from dataclasses import dataclass

from hil.autopilot import Autopilot, ControlStep
from hil.can_error_rule import BUS_OFF_FAULT, CanErrorMonitor
from hil.config import CanErrorRule
from hil.health import SENSOR_NODES, THRUSTER_NODES, HealthConfig, SafeState, node_state, safe_action
from hil.vehicle_inputs import VehicleInputs


@dataclass
class VehicleOutput:
    step: ControlStep
    setpoints_N: tuple[float, float, float, float]
    safe: SafeState
    node_states: dict[str, str]
    can_states: dict[str, str] | None = None  # node -> error_active | error_passive | bus_off | bus_off_fault


MODES = ("disarmed", "armed", "failsafe")
ALL_NODES = (*SENSOR_NODES, *THRUSTER_NODES)


def _latest(a: float | None, b: float | None) -> float | None:
    """The later of two times, either of which may be missing (None)."""
    if a is None:
        return b
    return a if b is None or a >= b else b


FAILSAFE_ACTIONS = ("hold_depth", "zero_thrust", "surface")


class VehicleSoftware:
    """Mode machine (docs/link.md): disarmed -> all setpoints zero; armed -> control; failsafe ->
    `failsafe_action` (hold_depth: zero horizontal thrust, keep depth control; zero_thrust;
    surface: zero horizontal thrust, depth reference to the surface) until the operator re-arms."""

    def __init__(
        self,
        inputs: VehicleInputs,
        pilot: Autopilot,
        periods_s: dict[str, float],
        health: HealthConfig = HealthConfig(),
        mode: str = "armed",
        failsafe_action: str = "hold_depth",
        node_ids: dict[str, int] | None = None,
        can_errors: CanErrorRule | None = None,
    ):
        if failsafe_action not in FAILSAFE_ACTIONS:
            raise ValueError(f"failsafe_action must be one of {FAILSAFE_ACTIONS}, got {failsafe_action!r}")
        self.inputs = inputs
        self.pilot = pilot
        self.periods = periods_s
        self.node_ids = dict(node_ids or {})  # node -> CANopen node id (the DBC's NodeId)
        self.health_now_s = 0.0  # the health clock of the last step (node ages)
        self.scenario_time_s = 0.0  # the references' clock: stands still while disarmed
        self._held_s = 0.0  # time spent disarmed (not in the scenario's clock)
        self._last_t_s: float | None = None
        self.health = health
        self.safe = SafeState()
        self.mode = mode
        self.mode_reason = "start"
        self.failsafe_action = failsafe_action
        self.data_faults: dict[str, str] = {}  # sensor node -> "stuck ..." / "delayed ..." (docs/can.md)
        self._delayed: dict[str, str] = {}
        self._seen: dict[str, int] = {}
        if can_errors is None:  # the packaged rule (configs/can_errors.toml)
            from hil.config import load_can_errors

            can_errors = load_can_errors()
        self.can = CanErrorMonitor(can_errors)
        self.can_states: dict[str, str] = {}

    def set_mode(self, mode: str, reason: str) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if mode == "failsafe" and self.mode != "failsafe" and self.failsafe_action == "surface":
            from hil.config import ReferenceSpec  # surface: depth reference to 0 m (the filter ramps it)

            self.pilot.channels["heave"].set_reference(
                ReferenceSpec(shape="constant", kind="position", amplitude=0.0, offset=0.0)
            )
        self.mode, self.mode_reason = mode, reason

    def _check_data(self, step_k: int | None) -> dict[str, str]:
        """Sensor data that keeps coming but cannot be trusted: delayed (the newest frame's step stamp
        is older than `max_delay_s` at control step k; judged when a new frame arrived, else the last
        verdict stands) or stuck (`stuck_samples` identical frames in a row from a noisy sensor)."""
        inp, cfg = self.inputs, self.health
        dt = getattr(self.pilot, "dt", None)
        out: dict[str, str] = {}
        for n in SENSOR_NODES:
            count = inp.data_frames.get(n, 0)
            if step_k is not None and dt and count != self._seen.get(n, 0):
                lag = ((step_k - inp.data_step.get(n, step_k)) & 0xFFFF) * dt
                if lag > cfg.max_delay_s + 1e-9:
                    self._delayed[n] = f"delayed {lag:.2f} s"
                else:
                    self._delayed.pop(n, None)
            self._seen[n] = count
            if n in cfg.stuck_nodes and inp.same_run.get(n, 0) >= cfg.stuck_samples:
                out[n] = f"stuck: {inp.same_run[n]} identical frames"
            elif n in self._delayed:
                out[n] = self._delayed[n]
        return out

    def node_states(self, now_s: float, step_k: int | None = None) -> dict[str, str]:
        inp = self.inputs
        self.data_faults = self._check_data(step_k)
        for node, code, t in inp.emcy:
            self.can.report(node, code, t)
        inp.emcy.clear()
        self.can_states = self.can.states(ALL_NODES, now_s)
        for n in SENSOR_NODES:  # repeated bus-off: a node fault, the sensor's safe action (as lost)
            if self.can_states[n] == BUS_OFF_FAULT and n not in self.data_faults:
                self.data_faults[n] = self.can.reason(n)
        out = {}
        data, beat = inp.last_data_s, inp.last_heartbeat_s
        periods, faults, health = self.periods, self.data_faults, self.health
        for n in SENSOR_NODES:
            out[n] = node_state(now_s, _latest(data.get(n), beat.get(n)), periods.get(n, 0.1), n in faults, health)
        for i, n in enumerate(THRUSTER_NODES):
            out[n] = node_state(
                now_s,
                _latest(data.get(n), beat.get(n)),
                periods.get(n, 0.1),
                bool(inp.thrusters[i].fault_bits & 0b1011) or self.can_states[n] == BUS_OFF_FAULT,
                health,
            )
        return out

    def step(self, t_s: float, health_now_s: float | None = None) -> VehicleOutput:
        """Control at control instant t_s; node ages judged at health_now_s (default t_s).

        While disarmed the references hold (docs/station.md "References while disarmed"): the
        scenario's clock (``scenario_time_s``, what the reference shapes see) stands still, and
        each DOF's reference is re-seeded at the measured position with zero velocity, so
        nothing integrates and the error is zero until the operator arms."""
        dt = getattr(self.pilot, "dt", None)
        self.health_now_s = t_s if health_now_s is None else health_now_s
        states = self.node_states(self.health_now_s, round(t_s / dt) if dt else None)
        self.safe = safe_action(states, self.data_faults)
        if self.mode == "disarmed" and self._last_t_s is not None:
            self._held_s += t_s - self._last_t_s
        self._last_t_s = t_s
        self.scenario_time_s = t_s - self._held_s
        cs = self.pilot.step(self.scenario_time_s, self.inputs.sensors)
        cs.t_s = t_s  # the record's time is the control instant, not the references' clock
        if self.mode == "disarmed":
            self._hold_references(cs)
        sp = cs.setpoints_N
        if self.safe.horizontal == "zero":
            sp = (0.0, 0.0, sp[2], sp[3])
        if self.safe.vertical == "zero":
            sp = (sp[0], sp[1], 0.0, 0.0)
        if self.mode == "disarmed":
            sp = (0.0, 0.0, 0.0, 0.0)
        elif self.mode == "failsafe":
            if self.failsafe_action == "zero_thrust":
                sp = (0.0, 0.0, 0.0, 0.0)
            else:
                sp = (0.0, 0.0, sp[2], sp[3])
        cs.setpoints_N = sp
        return VehicleOutput(cs, sp, self.safe, states, dict(self.can_states))

    def _hold_references(self, cs) -> None:
        """Disarmed: every reference generator restarts from the measured position, at rest."""
        for d, ch in self.pilot.channels.items():
            cs.refs[d] = ch.reference.hold_at(cs.positions[d])
