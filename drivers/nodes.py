"""Emulated HCS12 boards: one object per node, each with its CAN identity, rate, heartbeat and
fault state (issue 3). Nodes produce and consume *physical* signal dicts keyed by DBC message
name; encoding to frames is the transport's job (drivers.can_codec), so the same node runs
in-process, in lockstep and in real time. The sensor physics is injected as a callable, so
drivers/ never imports the plant.

Faults (per node, settable at run time): silence, stuck value, extra noise, bias step,
delayed frames, corrupted frames (CAN error confinement, drivers/can_errors.py); thrusters also:
dead or stuck propeller.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from drivers.can_errors import CanController

NMT_OPERATIONAL = 5
NMT_PRE_OPERATIONAL = 127

# fault bits of THR_STATUS (configs/can/snorkel.dbc, signal fault_bits)
FAULT_DEAD = 1
FAULT_STUCK = 2
FAULT_TIMEOUT = 4

FAULT_KINDS = (
    "silence",
    "stuck",
    "noise",
    "bias",
    "delay",
    "prop_dead",
    "prop_stuck",
    "corrupt",
    "corrupt_rx",
    "clear",
)
#: One line per fault kind (the operator's fault dialog shows them); ``value`` as the kind reads it.
FAULT_MEANINGS = {
    "silence": "the node sends nothing, heartbeat included (-> stale, then lost)",
    "stuck": "data frames repeat the last value (a noisy sensor -> fault)",
    "noise": "extra Gaussian noise, value = std in each signal's own unit",
    "bias": "value added to every non-counter signal",
    "delay": "every frame delayed by value seconds",
    "prop_dead": "thruster nodes: the propeller stops (fault bit DEAD)",
    "prop_stuck": "thruster nodes: the propeller keeps its speed (fault bit STUCK)",
    "corrupt": "a fraction value (0 < value <= 1; 0 = all) of the node's frames fail on the wire: "
    "transmit errors -> error-passive, bus-off (drivers/can_errors.py)",
    "corrupt_rx": "a fraction value (0 < value <= 1; 0 = all) of the frames the node receives fail its "
    "receive checks: receive errors -> error-passive; a thruster drops its bad setpoints (drivers/can_errors.py)",
    "clear": "every fault of the node ends",
}

Frame = tuple[str, dict[str, float]]


@dataclass
class NodeFaults:
    silence: bool = False
    stuck: bool = False
    extra_noise_std: float = 0.0  # in each signal's own unit
    bias: float = 0.0  # added to every non-counter signal
    delay_s: float = 0.0
    prop_dead: bool = False
    prop_stuck: bool = False
    corrupt: float = 0.0  # fraction of transmission attempts that fail (drivers/can_errors.py)
    corrupt_rx: float = 0.0  # fraction of received frames that fail the node's receive checks (ditto)

    def any(self) -> bool:
        return any(
            (
                self.silence,
                self.stuck,
                self.extra_noise_std,
                self.bias,
                self.delay_s,
                self.prop_dead,
                self.prop_stuck,
                self.corrupt,
                self.corrupt_rx,
            )
        )

    def apply(self, kind: str, value: float = 0.0) -> None:
        """Set one fault; raises ValueError naming the kind when it is unknown."""
        if kind == "clear":
            self.__init__()  # type: ignore[misc]
        elif kind == "silence":
            self.silence = bool(value) if value else True
        elif kind == "stuck":
            self.stuck = True
        elif kind == "noise":
            self.extra_noise_std = float(value)
        elif kind == "bias":
            self.bias = float(value)
        elif kind == "delay":
            self.delay_s = float(value)
        elif kind == "prop_dead":
            self.prop_dead = True
        elif kind == "prop_stuck":
            self.prop_stuck = True
        elif kind == "corrupt":
            if not (math.isfinite(value) and 0.0 <= value <= 1.0):
                raise ValueError(f"fault kind 'corrupt' needs value in 0..1 (0: every frame), got {value}")
            self.corrupt = float(value) or 1.0
        elif kind == "corrupt_rx":
            if not (math.isfinite(value) and 0.0 <= value <= 1.0):
                raise ValueError(f"fault kind 'corrupt_rx' needs value in 0..1 (0: every frame), got {value}")
            self.corrupt_rx = float(value) or 1.0
        else:
            raise ValueError(f"unknown fault kind '{kind}' (expected one of {', '.join(FAULT_KINDS)})")


@dataclass
class EmulatedNode:
    """A board: name, heartbeat, fault state and a queue for delayed frames."""

    name: str
    heartbeat_message: str
    heartbeat_period_s: float
    faults: NodeFaults = field(default_factory=NodeFaults)
    nmt_state: int = NMT_OPERATIONAL
    noise: Callable[[], float] | None = None
    _next_heartbeat_s: float = 0.0
    _delayed: deque = field(default_factory=deque)
    _last: dict[str, Frame] = field(default_factory=dict)
    #: fault confinement (drivers/can_errors.py); None: frames go out as shaped (no error model)
    can: CanController | None = None
    #: what the board's firmware makes of a faulted (biased, noisy) value before it sends it:
    #: ``fit(message, signals) -> signals`` inside what its frame can carry (the world builds it
    #: from the DBC: hil/world.py ``board_output``); None: sent as shaped
    fit: Callable[[str, dict[str, float]], dict[str, float]] | None = None
    _step: int = 0

    def _wire(self, t_s: float, frames: list[Frame]) -> list[Frame]:
        """What of ``frames`` reaches the bus through the node's CAN controller (EMCY frames added)."""
        can = self.can
        if can is None or can.passes_unchanged(self.faults.corrupt):
            return frames
        bits = self.fault_bits() if isinstance(self, ThrusterNode) else 0
        return can.transmit(t_s, frames, self.faults.corrupt, self._step, bits)

    def _shape(self, t_s: float, frames: list[Frame]) -> list[Frame]:
        """Apply stuck/noise/bias/delay/silence to this node's data frames at time t_s."""
        f = self.faults
        if not (f.stuck or f.extra_noise_std or f.bias or f.delay_s or f.silence or self._delayed):
            last = self._last  # a healthy board: every frame as sampled, remembered for a later "stuck"
            for fr in frames:
                last[fr[0]] = fr
            return self._wire(t_s, frames)
        out: list[Frame] = []
        for name, sig in frames:
            if f.stuck and name in self._last:
                sig = dict(self._last[name][1])
                sig["step"] = frames[0][1].get("step", 0)
            elif f.extra_noise_std or f.bias:
                sig = {
                    k: (
                        v
                        if k in ("step", "fault_bits")
                        else v
                        + f.bias
                        + (f.extra_noise_std * self.noise() if self.noise and f.extra_noise_std else 0.0)
                    )
                    for k, v in sig.items()
                }
                if self.fit is not None:
                    sig = self.fit(name, sig)
            if not f.stuck:
                self._last[name] = (name, sig)
            out.append((name, sig))
        if f.delay_s > 0.0:
            for fr in out:
                self._delayed.append((t_s + f.delay_s, fr))
            out = []
        while self._delayed and self._delayed[0][0] <= t_s + 1e-9:
            out.append(self._delayed.popleft()[1])
        if f.silence:
            return []
        return self._wire(t_s, out)

    def heartbeat(self, t_s: float) -> list[Frame]:
        if self.faults.silence or t_s + 1e-9 < self._next_heartbeat_s:
            return []
        self._next_heartbeat_s = t_s + self.heartbeat_period_s
        return self._wire(t_s, [(self.heartbeat_message, {"state": float(self.nmt_state)})])


class SensorNode(EmulatedNode):
    """A sensor board: `read()` returns {message: signals} in physical units at its sample instant."""

    def __init__(
        self,
        name: str,
        heartbeat_message: str,
        heartbeat_period_s: float,
        read: Callable[[], Mapping[str, dict[str, float]]],
        noise: Callable[[], float] | None = None,
    ):
        super().__init__(name, heartbeat_message, heartbeat_period_s, noise=noise)
        self.read = read

    def sample(self, t_s: float, step: int) -> list[Frame]:
        self._step = step
        stamp = {"step": float(step & 0xFFFF)}
        return self._shape(t_s, [(msg, {**sig, **stamp}) for msg, sig in self.read().items()])


class ThrusterNode(EmulatedNode):
    """A thruster board: closes its propeller-speed loop from a thrust setpoint (N) with its
    datasheet C_t; zeroes the setpoint when none valid arrived for `timeout_s` (as real motor
    controllers do), so a frozen or killed controller leaves no thruster running."""

    def __init__(
        self,
        name: str,
        heartbeat_message: str,
        heartbeat_period_s: float,
        status_message: str,
        speed_setpoint: Callable[[float], float],
        timeout_s: float,
        current_A: Callable[[float], float],
    ):
        super().__init__(name, heartbeat_message, heartbeat_period_s)
        self.status_message = status_message
        self._speed_setpoint = speed_setpoint
        self._current = current_A
        self.timeout_s = timeout_s
        self.thrust_setpoint_N = 0.0
        self.last_setpoint_s = -math.inf
        self.timed_out = True
        self._stuck_speed: float | None = None

    def on_setpoint(self, thrust_N: float, t_s: float) -> None:
        self.thrust_setpoint_N = thrust_N
        self.last_setpoint_s = t_s
        self.timed_out = False

    def speed_command(self, t_s: float, omega_now: float) -> float:
        """Propeller-speed setpoint (rad/s) the node's loop holds from t_s on."""
        if t_s - self.last_setpoint_s > self.timeout_s + 1e-9:
            self.timed_out = True
            self.thrust_setpoint_N = 0.0
        if self.faults.prop_dead:
            return 0.0
        if self.faults.prop_stuck:
            if self._stuck_speed is None:
                self._stuck_speed = omega_now
            return self._stuck_speed
        self._stuck_speed = None
        return self._speed_setpoint(self.thrust_setpoint_N)

    def fault_bits(self) -> int:
        return (
            (FAULT_DEAD if self.faults.prop_dead else 0)
            | (FAULT_STUCK if self.faults.prop_stuck else 0)
            | (FAULT_TIMEOUT if self.timed_out else 0)
        )

    def status(self, t_s: float, step: int, omega_rad_s: float, omega_cmd_rad_s: float, thrust_N: float) -> list[Frame]:
        self._step = step
        sig = {
            "prop_speed_rad_s": omega_rad_s,
            "prop_speed_setpoint_rad_s": omega_cmd_rad_s,
            "current_A": self._current(thrust_N),
            "fault_bits": float(self.fault_bits()),
            "step": float(step & 0xFFFF),
        }
        return self._shape(t_s, [(self.status_message, sig)])
