"""Vehicle side of the CAN data: decoded frames -> latest sensor values, thruster status and
per-node heartbeat bookkeeping. No I/O: the transport hands in decoded frames with a time."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from operator import itemgetter

from hil.autopilot import SensorValues

SENSOR_MESSAGES = {
    "GYRO_RATES": "gyro",
    "HMR3000_ATTITUDE": "hmr3000",
    "PRESSURE_DEPTH": "pressure",
    "DVL_VELOCITY": "dvl",
}
THRUSTER_STATUS = {"THR_STATUS_PORT": 0, "THR_STATUS_STBD": 1, "THR_STATUS_VFWD": 2, "THR_STATUS_VAFT": 3}
THRUSTER_NODE = {m: f"thruster_{m[len('THR_STATUS_') :].lower()}" for m in THRUSTER_STATUS}
_HEARTBEAT_NODE: dict[str, str] = {}  # HEARTBEAT_<NODE> -> node, filled as heartbeats arrive


@dataclass
class ThrusterStatus:
    prop_speed_rad_s: float = 0.0
    prop_speed_setpoint_rad_s: float = 0.0
    current_A: float = 0.0
    fault_bits: int = 0


@dataclass
class VehicleInputs:
    sensors: SensorValues = field(default_factory=SensorValues)
    thrusters: list[ThrusterStatus] = field(default_factory=lambda: [ThrusterStatus() for _ in range(4)])
    last_data_s: dict[str, float] = field(default_factory=dict)  # node -> time of last data frame
    last_heartbeat_s: dict[str, float] = field(default_factory=dict)  # node -> time of last heartbeat
    nmt_state: dict[str, int] = field(default_factory=dict)
    frames_rx: int = 0
    data_frames: dict[str, int] = field(default_factory=dict)  # sensor node -> data frames accepted
    same_run: dict[str, int] = field(default_factory=dict)  # sensor node -> consecutive identical frames
    data_step: dict[str, int] = field(default_factory=dict)  # sensor node -> step stamp of its newest frame
    emcy: list[tuple[str, int, float]] = field(default_factory=list)  # (node, error code, t_s), not yet judged
    _last_values: dict[str, tuple] = field(default_factory=dict)
    _last_step: dict[str, int] = field(default_factory=dict)
    _values_of: dict[str, itemgetter] = field(default_factory=dict)  # message -> its signals but "step"
    _handlers: dict[str, Callable[[str, dict[str, float], float], None]] = field(default_factory=dict)

    def _newer(self, name: str, sig: dict[str, float]) -> bool:
        """Frames of one message may arrive out of order (several sockets): keep the newest step."""
        step = int(sig.get("step", 0))
        last = self._last_step.get(name)
        if last is not None and ((step - last) & 0xFFFF) >= 0x8000:
            return False
        self._last_step[name] = step
        return True

    def ingest(self, name: str, sig: dict[str, float], t_s: float) -> None:
        """Apply one decoded frame received at t_s."""
        self.ingest_all(((name, sig),), t_s)

    def ingest_all(self, frames: Iterable[tuple[str, dict[str, float]]], t_s: float) -> None:
        """Apply decoded frames (message name, signals), all received at t_s, in order."""
        handlers = self._handlers
        for name, sig in frames:
            self.frames_rx += 1
            handle = handlers.get(name)
            if handle is None:
                handle = handlers[name] = self._handler_for(name)
            handle(name, sig, t_s)

    def _handler_for(self, name: str) -> Callable[[str, dict[str, float], float], None]:
        """What a frame of message `name` updates (chosen once per message name)."""
        if name in SENSOR_MESSAGES:
            return self._on_sensor_data
        if name in THRUSTER_STATUS:
            return self._on_thruster_status
        if name.startswith("EMCY_"):  # CAN error state reports (hil/can_error_rule.py reads them)
            return self._on_emcy
        if name.startswith("HEARTBEAT_"):
            return self._on_heartbeat
        return self._ignore  # e.g. THR_SETPOINT_* (the vehicle's own frames heard back)

    def _ignore(self, name: str, sig: dict[str, float], t_s: float) -> None:
        pass

    def _on_sensor_data(self, name: str, sig: dict[str, float], t_s: float) -> None:
        if "step" in sig and not self._newer(name, sig):
            return
        s = self.sensors
        if name == "GYRO_RATES":
            s.yaw_rate_rad_s = sig["yaw_rate_rad_s"]
        elif name == "HMR3000_ATTITUDE":
            s.heading_rad = sig["heading_rad"]
        elif name == "PRESSURE_DEPTH":
            s.depth_m = sig["depth_m"]
            s.heave_velocity_m_s = sig["heave_velocity_m_s"]
        else:  # DVL_VELOCITY
            s.surge_m_s, s.sway_m_s, s.dvl_heave_m_s = sig["surge_m_s"], sig["sway_m_s"], sig["heave_m_s"]
        node = SENSOR_MESSAGES[name]
        get = self._values_of.get(name)
        if get is None:  # the signals of a message come in the DBC's order, every frame the same
            get = self._values_of[name] = itemgetter(*(k for k in sig if k != "step"))
        vals = get(sig)
        self.same_run[node] = self.same_run.get(node, 0) + 1 if self._last_values.get(node) == vals else 1
        self._last_values[node] = vals
        self.data_frames[node] = self.data_frames.get(node, 0) + 1
        self.data_step[node] = int(sig.get("step", 0))
        self.last_data_s[node] = t_s

    def _on_thruster_status(self, name: str, sig: dict[str, float], t_s: float) -> None:
        if "step" in sig and not self._newer(name, sig):
            return
        th = self.thrusters[THRUSTER_STATUS[name]]
        th.prop_speed_rad_s = sig["prop_speed_rad_s"]
        th.prop_speed_setpoint_rad_s = sig["prop_speed_setpoint_rad_s"]
        th.current_A = sig["current_A"]
        th.fault_bits = int(sig["fault_bits"])
        self.last_data_s[THRUSTER_NODE[name]] = t_s

    def _on_emcy(self, name: str, sig: dict[str, float], t_s: float) -> None:
        if "step" in sig and not self._newer(name, sig):
            return
        self.emcy.append((name[len("EMCY_") :].lower(), int(sig["error_code"]), t_s))

    def _on_heartbeat(self, name: str, sig: dict[str, float], t_s: float) -> None:
        if "step" in sig and not self._newer(name, sig):
            return
        node = _HEARTBEAT_NODE.get(name)
        if node is None:
            node = _HEARTBEAT_NODE[name] = name[len("HEARTBEAT_") :].lower()
        self.last_heartbeat_s[node] = t_s
        self.nmt_state[node] = int(sig["state"])
