"""The world: the truth. Plant + emulated HCS12 nodes, advanced one control period at a time.

Per control step k -> k+1 (lockstep and in-process alike):
  1. thruster nodes take the setpoints the vehicle sent for step k and hold speed setpoints;
  2. the plant is integrated at its own fixed step (default 10 ms) to t_{k+1}; each thruster node's
     setpoint watchdog is checked at every sub-step (a node whose last setpoint is older than its
     timeout zeroes its speed command from the first sub-step past it; never in a healthy run); sensor nodes
     sample whenever their DBC cycle time falls due inside the period (HMR3000 at 50 ms);
  3. the frames sampled up to t_{k+1} (and due heartbeats) are returned for the bus.
No I/O here: the transport encodes, sends and receives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drivers.can_codec import CanCodec
from drivers.can_errors import controller_for
from drivers.nodes import Frame, SensorNode, ThrusterNode
from hil import plant as P
from hil.config import Scenario, SensorsConfig, ThrustersConfig, TruthProfile, VehicleConfig
from hil.faults import FaultSchedule, undo
from hil.kernel.plant_rk4 import integrate, pack
from hil.sensors import DvlModel, GyroModel, HmrModel, Noise, PressureModel
from hil.thrusters import NAMES, Allocation

THRUSTER_NODES = tuple(f"thruster_{n}" for n in NAMES)
SENSOR_NODES = ("gyro", "hmr3000", "pressure", "dvl")


def board_output(codec: CanCodec, wrapped=HmrModel.WRAPPED):
    """``fit(message, signals)`` for EmulatedNode: what a board sends of a faulted value (a bias or
    extra noise, drivers/nodes.py). An angle the sensor wraps (the compass heading) is wrapped into
    its DBC range; any other value is saturated at the ends of its DBC range, as a board's firmware
    holds a reading at full scale. A healthy board's values are in range by its model; without this
    a bias on a heading near 2 pi was a frame the world could not encode, and the world stopped."""
    ranges: dict[str, dict[str, tuple[float, float, bool]]] = {}

    def limits(message: str) -> dict[str, tuple[float, float, bool]]:
        lim = ranges.get(message)
        if lim is None:
            lim = ranges[message] = {
                sig: (*codec.signal_range(message, sig), (message, sig) in wrapped)
                for sig in codec.signal_names(message)
            }
        return lim

    def fit(message: str, signals: dict[str, float]) -> dict[str, float]:
        lim = limits(message)
        out = {}
        for k, v in signals.items():
            lo, hi, wraps = lim[k]
            if wraps:
                v = lo + (v - lo) % (hi - lo)
            out[k] = hi if v > hi else lo if v < lo else v
        return out

    return fit


@dataclass(frozen=True, slots=True)
class TruthSample:
    """True state at a control instant (float64, simulated time)."""

    step: int
    t_s: float
    state: P.PlantState
    thrust_N: tuple[float, float, float, float]
    omega_cmd: tuple[float, float, float, float]
    contact: P.Contact
    surge_distance_m: float


class World:
    def __init__(
        self,
        scenario: Scenario,
        truth: TruthProfile,
        vehicle: VehicleConfig,
        thrusters: ThrustersConfig,
        sensors: SensorsConfig,
        codec: CanCodec,
        control_period_s: float,
        seed: int,
        plant_dt_s: float = 0.01,
    ):
        self.codec = codec
        self.period = control_period_s
        self.n_sub = max(1, round(control_period_s / plant_dt_s))
        self.dt = control_period_s / self.n_sub
        self.params = P.PlantParams.build(vehicle, truth, thrusters, scenario.conditions)
        self._packed = pack(self.params)  # the compiled kernel's view of the same numbers
        self.alloc = Allocation.from_config(thrusters)
        self.state = P.PlantState(depth=scenario.initial_depth_m, psi=math.radians(scenario.initial_heading_deg))
        self.contact = P.Contact()
        self.step_index = 0
        self.surge_distance_m = 0.0
        seeds = np.random.SeedSequence(seed).spawn(8)
        per = {n: codec.cycle_time_s(codec.messages_sent_by(n)[0]) for n in SENSOR_NODES}
        self.gyro = GyroModel(sensors, Noise(seeds[0]), per["gyro"])
        self.hmr = HmrModel(sensors, Noise(seeds[1]))

        quantise_depth = codec.message_functions("PRESSURE_DEPTH").transcode

        def qd(d: float) -> float:  # the depth the DBC can carry [m] (FrameError beyond its range)
            return quantise_depth({"depth_m": d, "heave_velocity_m_s": 0.0, "step": 0})["depth_m"]

        self.pressure = PressureModel(
            sensors,
            Noise(seeds[2]),
            per["pressure"],
            qd,
            scenario.conditions.depth_noise_scale,
            scenario.initial_depth_m,
        )
        self.dvl = DvlModel(sensors, Noise(seeds[3]))
        hb = codec.heartbeat_period_s
        self.sensor_nodes = {
            "gyro": SensorNode("gyro", "HEARTBEAT_GYRO", hb("gyro"), self._read_gyro, Noise(seeds[4])),
            "hmr3000": SensorNode("hmr3000", "HEARTBEAT_HMR3000", hb("hmr3000"), self._read_hmr, Noise(seeds[5])),
            "pressure": SensorNode(
                "pressure", "HEARTBEAT_PRESSURE", hb("pressure"), self._read_pressure, Noise(seeds[6])
            ),
            "dvl": SensorNode("dvl", "HEARTBEAT_DVL", hb("dvl"), self._read_dvl, Noise(seeds[7])),
        }
        self._period_sub = {n: max(1, round(per[n] / self.dt)) for n in SENSOR_NODES}
        lcm = math.lcm(*self._period_sub.values())  # sub-steps at which some sensor samples, mod lcm
        self._due = tuple(any(j % k == 0 for k in self._period_sub.values()) for j in range(lcm))
        self._sampling = tuple(  # sub-step mod lcm -> the sensor boards that sample then, in board order
            tuple((n, node) for n, node in self.sensor_nodes.items() if j % self._period_sub[n] == 0)
            for j in range(lcm)
        )
        self._stops_at: dict[int, tuple[int, ...]] = {}
        v_bus = thrusters.model.bus_voltage_V
        npw = thrusters.limits.thrust_per_watt_N_per_W

        i_max = codec.signal_range(f"THR_STATUS_{NAMES[0].upper()}", "current_A")[1]

        def current(t: float) -> float:  # thruster current [A] from thrust [N], within the DBC's range
            return min(abs(t) / npw / v_bus, i_max)

        self.thruster_nodes = [
            ThrusterNode(
                node,
                f"HEARTBEAT_{node.upper()}",
                hb(node),
                f"THR_STATUS_{n.upper()}",
                self.alloc.speed_setpoint,
                thrusters.model.setpoint_timeout_s,
                current,
            )
            for node, n in zip(THRUSTER_NODES, NAMES)
        ]
        self.omega_cmd = (0.0, 0.0, 0.0, 0.0)
        self.thrust_N = (0.0, 0.0, 0.0, 0.0)
        self.nodes = {**self.sensor_nodes, **{n.name: n for n in self.thruster_nodes}}
        self._beating = (*self.sensor_nodes.values(), *self.thruster_nodes)  # heartbeat order
        fit = board_output(codec)
        for node in self.nodes.values():  # CAN fault confinement per board (drivers/can_errors.py)
            node.can = controller_for(node.name, codec)
            node.fit = fit
        self.faults = FaultSchedule(scenario.faults)
        #: the frames each board sends itself (a receive fault counts the others' frames: docs/can.md)
        self._own_frames = {n: frozenset(codec.messages_sent_by(n)) for n in self.nodes}
        self.external: frozenset[str] = frozenset()  # sensor nodes run by `snorkel-hil node NAME`
        self.external_events: dict[str, list] = {}

    # -- external nodes (hil/transport/external_nodes.py, `snorkel-hil node NAME`) ---------------
    def set_external(self, names) -> None:
        """Sensor boards hosted by a process of their own: for them the world records, in order, what
        the board must do (("s", t, step, truth) sample, ("h", t) heartbeat, ("f", kind, value) /
        ("c", kind) fault on/off) instead of producing their frames; `take_external_events()`."""
        bad = [n for n in names if n not in self.sensor_nodes]
        if bad:
            raise ValueError(
                f"external nodes: only sensor boards can run in a process of their own "
                f"({', '.join(self.sensor_nodes)}), got {', '.join(bad)}"
            )
        self.external = frozenset(names)
        self.external_events = {n: [] for n in self.external}

    def take_external_events(self) -> dict[str, list]:
        ev, self.external_events = self.external_events, {n: [] for n in self.external}
        return ev

    def external_truth(self) -> tuple[float, ...]:
        """What a sensor board samples from: u, v, w, r, depth, psi of the plant now."""
        st = self.state
        return (st.u, st.v, st.w, st.r, st.depth, st.psi)

    # -- faults (hil/faults.py): applied at control instants, before that instant's samples --
    def inject(self, node: str, kind: str, value: float = 0.0) -> None:
        """Set fault `kind` on board `node` now (NodeFaults.apply; 'clear' resets the node)."""
        if node not in self.nodes:
            raise ValueError(f"unknown node '{node}' (expected one of {', '.join(self.nodes)})")
        self.nodes[node].faults.apply(kind, value)
        can = self.nodes[node].can
        if kind == "corrupt_rx" and can is not None:
            can.received = 0  # the receive errors' spread starts with the fault
        if node in self.external:
            self.external_events[node].append(("f", kind, value))

    def clear_fault(self, node: str, kind: str) -> None:
        """End fault `kind` on `node` (other faults of the node stay)."""
        undo(self.nodes[node].faults, kind)
        if node in self.external:
            self.external_events[node].append(("c", kind))

    def _apply_faults(self, t_s: float) -> None:
        if self.faults:
            for a in self.faults.due(t_s):
                if a.start:
                    self.inject(a.node, a.kind, a.value)
                else:
                    self.clear_fault(a.node, a.kind)

    # -- sensor reads (physical values; the codec quantises) --------------------------------
    def _read_gyro(self) -> dict[str, dict[str, float]]:
        roll, pitch, yaw = self.gyro.read((0.0, 0.0, self.state.r))
        return {"GYRO_RATES": {"roll_rate_rad_s": roll, "pitch_rate_rad_s": pitch, "yaw_rate_rad_s": yaw}}

    def _read_hmr(self) -> dict[str, dict[str, float]]:
        h, p, r = self.hmr.read(self.state.psi)
        return {"HMR3000_ATTITUDE": {"heading_rad": h, "pitch_rad": p, "roll_rad": r}}

    def _read_pressure(self) -> dict[str, dict[str, float]]:
        d, v = self.pressure.read(self.state.depth)
        return {"PRESSURE_DEPTH": {"depth_m": d, "heave_velocity_m_s": v}}

    def _read_dvl(self) -> dict[str, dict[str, float]]:
        u, v, w = self.dvl.read(self.state.u, self.state.v, self.state.w)
        return {"DVL_VELOCITY": {"surge_m_s": u, "sway_m_s": v, "heave_m_s": w}}

    # -- stepping -----------------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        return self.step_index * self.period

    def truth(self) -> TruthSample:
        return TruthSample(
            self.step_index, self.t_s, self.state, self.thrust_N, self.omega_cmd, self.contact, self.surge_distance_m
        )

    def _sample_all(self, t_s: float, sub_total: int) -> list[Frame]:
        frames: list[Frame] = []
        step = self.step_index
        for name, node in self._sampling[sub_total % len(self._sampling)]:
            if name in self.external:
                self.external_events[name].append(("s", t_s, step, self.external_truth()))
            else:
                frames += node.sample(t_s, step)
        return frames

    def _periodic(self, t_s: float) -> list[Frame]:
        """Thruster status and heartbeats, at the control instant."""
        frames: list[Frame] = []
        step, omega, cmd, thrust = self.step_index, self.state.omega, self.omega_cmd, self.thrust_N
        for i, node in enumerate(self.thruster_nodes):
            frames += node.status(t_s, step, omega[i], cmd[i], thrust[i])
        external = self.external
        for node in self._beating:
            if external and node.name in external:
                self.external_events[node.name].append(("h", t_s))
            else:
                frames += node.heartbeat(t_s)
        return frames

    def start(self) -> list[Frame]:
        """Frames of step 0 (t = 0), before any setpoint."""
        self._apply_faults(0.0)
        return self._received(0.0, self._sample_all(0.0, 0) + self._periodic(0.0))

    def apply_setpoints(self, setpoints_N: dict[int, float], t_s: float) -> None:
        """Setpoints (N) by thruster index that arrived for the current step."""
        dropped = self._receive_setpoints(setpoints_N, t_s) if self._rx_faulted() else ()
        for i, thrust in setpoints_N.items():
            if i not in dropped:
                self.thruster_nodes[i].on_setpoint(thrust, t_s)

    # -- receive-side CAN errors (the corrupt_rx fault; docs/can.md "CAN error states") ---------
    def _rx_faulted(self) -> list:
        """Boards whose receive side counts: under the fault, or with REC still above 0 after it (good
        frames bring it down)."""
        return [n for n in self.nodes.values() if n.can is not None and (n.faults.corrupt_rx or n.can.counters.rec)]

    def _receive_setpoints(self, setpoints_N: dict[int, float], t_s: float) -> set[int]:
        """Every board with a receive fault receives the setpoint frames (in thruster order); a
        thruster whose own setpoint fails its receive checks drops it.  Returns those thrusters."""
        order = sorted(setpoints_N)
        dropped: set[int] = set()
        for node in self._rx_faulted():
            took = node.can.receive(t_s, len(order), node.faults.corrupt_rx)
            if isinstance(node, ThrusterNode):
                i = self.thruster_nodes.index(node)
                if i in setpoints_N and not took[order.index(i)]:
                    dropped.add(i)
        return dropped

    def _received(self, t_s: float, frames: list[Frame]) -> list[Frame]:
        """Boards with a receive fault receive the other boards' frames of this instant (counters only:
        no board acts on another board's data)."""
        for node in self._rx_faulted():
            own = self._own_frames[node.name]
            node.can.receive(t_s, sum(1 for name, _ in frames if name not in own), node.faults.corrupt_rx)
        return frames

    def _watchdog_deadline(self) -> float:
        """Latest sub-step start time at which no armed thruster watchdog has fired yet (inf: none armed)."""
        return min(
            (n.last_setpoint_s + n.timeout_s + 1e-9 for n in self.thruster_nodes if not n.timed_out), default=math.inf
        )

    def _watchdog_fire(self, t_s: float, omega: tuple[float, ...]) -> float:
        """The thruster nodes whose setpoint timed out by t_s zero their speed command from this plant
        sub-step on (their status frame at the end of the period says so); returns the next deadline."""
        cmd = list(self.omega_cmd)
        for i, n in enumerate(self.thruster_nodes):
            if not n.timed_out and t_s - n.last_setpoint_s > n.timeout_s + 1e-9:
                cmd[i] = n.speed_command(t_s, omega[i])
        self.omega_cmd = tuple(cmd)  # type: ignore[assignment]
        return self._watchdog_deadline()

    def _stops(self, base: int) -> tuple[int, ...]:
        """Sub-steps j in 1..n_sub-1 of the period starting at sub-step `base` after which some
        sensor samples, then n_sub (the period's end): where World.advance's segments end."""
        key = base % len(self._due)
        stops = self._stops_at.get(key)
        if stops is None:
            due = self._due
            stops = self._stops_at[key] = tuple(j for j in range(1, self.n_sub) if due[(base + j) % len(due)]) + (
                self.n_sub,
            )
        return stops

    def advance(self) -> list[Frame]:
        """Integrate one control period and return the frames sampled during it (step k+1).

        The plant's sub-steps run in the compiled kernel (hil/kernel/plant_rk4.py) in segments:
        a segment ends where a sensor samples inside the period or a thruster watchdog fires, so
        nodes see the state of that very sub-step, as if stepped one by one.
        """
        t0 = self.t_s
        om = tuple(map(float, self.state.omega))  # floats: the kernel's one compiled signature
        self.omega_cmd = tuple([float(n.speed_command(t0, om[i])) for i, n in enumerate(self.thruster_nodes)])  # type: ignore[assignment]
        frames: list[Frame] = []
        base = self.step_index * self.n_sub
        p, dt, n_sub = self._packed, self.dt, self.n_sub
        s = tuple(map(float, self.state[:8]))
        surface = floor = wall = False
        wd = self._watchdog_deadline()
        cmd = self.omega_cmd  # floats (above); a firing watchdog replaces it
        j = 1
        for stop in self._stops(base):  # sub-steps after which sensors sample, then n_sub
            while j <= stop:
                if j > 1 and t0 + (j - 1) * dt > wd:  # a thruster watchdog fires inside the period
                    wd = self._watchdog_fire(t0 + (j - 1) * dt, om)
                    cmd = tuple(map(float, self.omega_cmd))
                j_end = stop
                if t0 + (stop - 1) * dt > wd:  # ... before `stop`: the segment ends where it fires
                    j_end = j
                    while j_end < stop and not t0 + j_end * dt > wd:
                        j_end += 1
                s, om, c_s, c_f, c_w, self.surge_distance_m = integrate(
                    p, s, om, cmd, dt, j_end - j + 1, self.surge_distance_m
                )
                surface, floor, wall = surface or c_s, floor or c_f, wall or c_w
                self.state = P.PlantState(*s, om)
                if j_end == stop < n_sub:
                    frames += self._sample_all(t0 + j_end * dt, base + j_end)
                j = j_end + 1
        st = self.state
        self.contact = P.Contact(bool(surface), bool(floor), bool(wall))
        self.step_index += 1
        u, w, r = st.u, st.w, st.r
        self.thrust_N = P.body_forces(self.params, u, w, r, st.omega)[3]  # type: ignore[assignment]
        self._apply_faults(self.t_s)
        frames += self._sample_all(self.t_s, base + self.n_sub)
        frames += self._periodic(self.t_s)
        return self._received(self.t_s, frames) if self._rx_faulted() else frames
