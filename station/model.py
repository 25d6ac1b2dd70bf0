"""The station's view of the vehicle, built only from what the link delivered.

Nothing here is ever set from what the operator asked for: the controller, the
reference, the mode and the scenario on screen are the ones the vehicle last
published.  A command's reply only goes to the event log (and its round-trip
time to the link figures), so a rejected command changes nothing that did not
change on the vehicle.

``VehicleModel`` is plain Python (no Textual, no Zenoh): the app feeds it with
``apply(kind, msg, rx_s)``, ``presence(...)`` and ``command_done(...)`` and
reads immutable ``*View`` snapshots from it on its redraw timer; tests and the
snapshot suite feed it directly with deterministic data.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

from google.protobuf.message import Message

from drivers import proto

#: How the station shows a DOF's position / velocity (SI on the link; yaw in degrees on screen). Which
#: DOFs there are comes from the vehicle (``VehicleDescription.dofs``); a name not listed here is
#: shown in SI.
DISPLAY_UNITS: dict[str, tuple[str, str]] = {"surge": ("m", "m/s"), "heave": ("m", "m/s"), "yaw": ("deg", "deg/s")}


def dof_units(dof: str) -> tuple[str, str]:
    return DISPLAY_UNITS.get(dof, ("SI", "SI/s"))


#: Telemetry older than this marks the link down even while the presence token is alive.
TELEMETRY_STALE_S = 0.6
#: Seconds of history kept per DOF for the plots.
HISTORY_S = 30.0

_D = math.pi / 180.0


@dataclass(frozen=True)
class PresetInfo:
    """A Table 10 preset as the vehicle names it (its numbers stay on the vehicle: configs/scenarios)."""

    name: str
    dof: str
    label: str


@dataclass(frozen=True)
class NodeInfo:
    name: str
    node_id: int
    heartbeat_period_s: float


@dataclass(frozen=True)
class VehicleDescription:
    """What the vehicle says about itself in its late-joiner snapshot (``[vehicle]`` of its
    config TOML, hil/vehicle_link.py ``describe``): the station keeps no copy of its own."""

    dofs: tuple[str, ...] = ()
    controllers: tuple[str, ...] = ()
    shapes: tuple[str, ...] = ()
    scenarios: tuple[str, ...] = ()
    presets: tuple[PresetInfo, ...] = ()
    nodes: tuple[NodeInfo, ...] = ()
    thrusters: tuple[str, ...] = ()
    thrust_max_N: float = math.nan
    while_disarmed: str = ""  # what the vehicle does with its references while disarmed

    @staticmethod
    def from_config(cfg: dict) -> VehicleDescription | None:
        """From the snapshot's parsed config TOML; None when it has no ``[vehicle]`` table."""
        v = cfg.get("vehicle")
        if not isinstance(v, dict):
            return None
        return VehicleDescription(
            tuple(v.get("dofs", ())),
            tuple(v.get("controllers", ())),
            tuple(v.get("shapes", ())),
            tuple(v.get("scenarios", ())),
            tuple(PresetInfo(p["name"], p["dof"], p.get("label", "")) for p in v.get("presets", ())),
            tuple(NodeInfo(n["name"], int(n["node_id"]), float(n["heartbeat_period_s"])) for n in v.get("nodes", ())),
            tuple(v.get("thrusters", ())),
            float(v.get("thrust_max_N", math.nan)),
            str(v.get("while_disarmed", "")),
        )


def to_display(dof: str, value: float) -> float:
    """SI on the link -> the unit shown (degrees for yaw)."""
    return value / _D if dof == "yaw" else value


def from_display(dof: str, value: float) -> float:
    return value * _D if dof == "yaw" else value


@dataclass(frozen=True)
class DofView:
    dof: str
    controller: str = "-"
    reference: float = math.nan
    measured: float = math.nan
    error: float = math.nan
    tau_demand: float = math.nan
    tau_applied: float = math.nan
    saturated: bool = False
    theta_f_norm: float = math.nan
    g_hat: float = math.nan
    t: tuple[float, ...] = ()
    ref_series: tuple[float, ...] = ()
    meas_series: tuple[float, ...] = ()
    note: str = ""  # while disarmed: the vehicle's word on its references (VehicleDescription.while_disarmed)


@dataclass(frozen=True)
class ThrusterRow:
    name: str
    setpoint_rad_s: float
    speed_rad_s: float
    thrust_N: float
    saturated: bool
    fault_bits: int


@dataclass(frozen=True)
class NodeRow:
    name: str
    node_id: int
    state: str
    heartbeat_age_s: float
    bad_frames: int
    #: CAN error state the vehicle judged from the node's EMCY frames (telemetry Node.can_state;
    #: error_active | error_passive | bus_off | bus_off_fault; "" in logs from before it: active)
    can_state: str = "error_active"
    bus_offs: int = 0


@dataclass(frozen=True)
class LinkView:
    up: bool = False
    ever_up: bool = False
    present: bool = False
    rtt_ms: float = math.nan
    missed_step_fraction: float = math.nan
    since_telemetry_s: float = math.nan
    endpoint: str = ""


@dataclass(frozen=True)
class ModeView:
    mode: str = "unknown"
    reason: str = ""
    scenario: str = ""
    progress: float = 0.0
    failsafe_action: str = ""
    recording: bool = False
    log_file: str = ""


@dataclass(frozen=True)
class EventLine:
    wall_s: float
    severity: str  # info | warning | error
    source: str
    text: str


@dataclass
class _Trace:
    t: deque = field(default_factory=lambda: deque(maxlen=4096))
    ref: deque = field(default_factory=lambda: deque(maxlen=4096))
    meas: deque = field(default_factory=lambda: deque(maxlen=4096))


class VehicleModel:
    """Latest telemetry, per-DOF history, link figures and the event log.

    ``clock`` (monotonic seconds) and ``wall`` (epoch seconds) are injectable so
    that snapshot tests render the same screen every time.
    """

    def __init__(
        self,
        vehicle_id: str = "",
        *,
        history_s: float = HISTORY_S,
        clock: Callable[[], float] = time.monotonic,
        wall: Callable[[], float] = time.time,
        max_events: int = 500,
    ) -> None:
        self.vehicle_id = vehicle_id
        self.history_s = history_s
        self.clock = clock
        self.wall = wall
        self.state: proto.VehicleState | None = None
        self.control: proto.Control | None = None
        self.thrusters: proto.Thrusters | None = None
        self.nodes: proto.NodeHealth | None = None
        self.bus: proto.BusStats | None = None
        self.mode: proto.Mode | None = None
        self.last_rx_s: float | None = None
        self.present = False
        self.ever_up = False
        self.rtt_ms = math.nan
        self.endpoint = ""
        self.recording = False
        self.log_file = ""
        self.events: deque[EventLine] = deque(maxlen=max_events)
        self.event_seq = 0  # bumps on every new event line (widgets redraw on change)
        self._traces: dict[str, _Trace] = {}  # per DOF the vehicle reports, created on its first sample
        self._steps: deque[int] = deque(maxlen=200)
        self._node_states: dict[str, str] = {}
        self.description: VehicleDescription | None = None  # from the vehicle's snapshot

    # ---- input ---------------------------------------------------------------------------------

    def apply(self, kind: str, msg: Message, rx_s: float | None = None) -> None:
        """One decoded telemetry message of ``kind`` (a keys.KINDS name), received at monotonic ``rx_s``."""
        rx = self.clock() if rx_s is None else rx_s
        if kind == "events":
            assert isinstance(msg, proto.Event)
            self.log(msg.severity or "info", msg.source or "vehicle", msg.text, wall_s=msg.stamp_ns / 1e9 or None)
            return
        self.last_rx_s = rx if self.last_rx_s is None else max(self.last_rx_s, rx)
        self.ever_up = True
        if kind == "state":
            self.state = msg  # type: ignore[assignment]
        elif kind == "control":
            self._apply_control(msg)  # type: ignore[arg-type]
        elif kind == "thrusters":
            self.thrusters = msg  # type: ignore[assignment]
        elif kind == "nodes":
            self._apply_nodes(msg)  # type: ignore[arg-type]
        elif kind == "bus":
            self.bus = msg  # type: ignore[assignment]
        elif kind == "mode":
            self._apply_mode(msg)  # type: ignore[arg-type]

    def _apply_control(self, msg: proto.Control) -> None:
        prev = self.control
        self.control = msg
        self._steps.append(int(msg.step))
        for dc in msg.dofs:
            tr = self._traces.get(dc.dof)
            if tr is None:
                tr = self._traces[dc.dof] = _Trace()
            if prev is not None and msg.sim_time_s < (tr.t[-1] if tr.t else -math.inf):
                tr.t.clear()  # vehicle restarted its clock
                tr.ref.clear()
                tr.meas.clear()
            tr.t.append(msg.sim_time_s)
            tr.ref.append(to_display(dc.dof, dc.reference_position))
            tr.meas.append(to_display(dc.dof, dc.measured_position))
            while tr.t and tr.t[0] < msg.sim_time_s - self.history_s:
                tr.t.popleft()
                tr.ref.popleft()
                tr.meas.popleft()
            if prev is not None:
                old = next((o for o in prev.dofs if o.dof == dc.dof), None)
                if old is not None and old.controller != dc.controller:
                    self.log("info", "vehicle", f"{dc.dof}: controller {old.controller} -> {dc.controller}")

    def _apply_nodes(self, msg: proto.NodeHealth) -> None:
        self.nodes = msg
        for n in msg.nodes:
            before = self._node_states.get(n.name)
            if before is not None and before != n.state and n.state in ("fault", "lost", "stale"):
                self.log("warning" if n.state == "stale" else "error", n.name, f"node {n.name}: {before} -> {n.state}")
            elif before is not None and before != n.state:
                self.log("info", n.name, f"node {n.name}: {before} -> {n.state}")
            self._node_states[n.name] = n.state

    def _apply_mode(self, msg: proto.Mode) -> None:
        prev = self.mode
        self.mode = msg
        if prev is None or prev.mode != msg.mode:
            sev = "error" if msg.mode == "failsafe" else "info"
            why = f" ({msg.reason})" if msg.reason else ""
            self.log(sev, "vehicle", f"mode {prev.mode if prev else '?'} -> {msg.mode}{why}")
        if prev is not None and prev.scenario != msg.scenario:
            self.log("info", "vehicle", f"scenario {prev.scenario or '-'} -> {msg.scenario or '-'}")

    def describe(self, description: VehicleDescription) -> None:
        """The vehicle's own description (late-joiner snapshot): dialogs offer what it accepts."""
        if self.description is None:
            self.log(
                "info",
                "vehicle",
                f"vehicle described itself: {len(description.dofs)} DOFs, "
                f"{len(description.nodes)} CAN nodes, {len(description.presets)} presets",
            )
        self.description = description

    def presence(self, present: bool) -> None:
        if present != self.present:
            self.log("info" if present else "error", "link", "vehicle present" if present else "vehicle presence lost")
        self.present = present
        if present:
            self.ever_up = True

    def command_sent(self, summary: str) -> None:
        self.log("info", "station", f"-> {summary}")

    def command_done(self, summary: str, applied: bool | None, reason: str, rtt_ms: float | None) -> None:
        """A command's outcome: applied / rejected (with the vehicle's reason) / None = no reply."""
        if rtt_ms is not None:
            self.rtt_ms = rtt_ms
        if applied is None:
            self.log("error", "station", f"<- {summary}: NO REPLY ({reason})")
        elif applied:
            self.log("info", "vehicle", f"<- {summary}: applied" + (f" ({reason})" if reason else ""))
        else:
            self.log("warning", "vehicle", f"<- {summary}: REJECTED: {reason}")

    def set_rtt(self, rtt_ms: float) -> None:
        self.rtt_ms = rtt_ms

    def set_recording(self, active: bool, log_file: str, error: str = "") -> None:
        if error:
            self.log("error", "recorder", error)
        elif active != self.recording:
            self.log("info", "recorder", f"recording to {log_file}" if active else f"recording stopped ({log_file})")
        self.recording, self.log_file = active, log_file

    def log(self, severity: str, source: str, text: str, wall_s: float | None = None) -> None:
        self.events.append(EventLine(self.wall() if wall_s is None else wall_s, severity, source, text))
        self.event_seq += 1

    # ---- output --------------------------------------------------------------------------------

    def since_telemetry_s(self) -> float:
        return math.nan if self.last_rx_s is None else max(0.0, self.clock() - self.last_rx_s)

    def link_up(self) -> bool:
        age = self.since_telemetry_s()
        return self.present and not math.isnan(age) and age <= TELEMETRY_STALE_S

    def missed_step_fraction(self) -> float:
        """Fraction of control samples the station did not receive, from gaps in ``Control.step`` (the
        smallest step increment = one sample).  A gap is a step the vehicle skipped (an overrun on a busy
        machine) or a sample the link lost: the two are not told apart, so the panel calls it "gaps",
        not tether loss."""
        s = list(self._steps)
        if len(s) < 3:
            return math.nan
        deltas = [b - a for a, b in zip(s, s[1:]) if b > a]
        if not deltas:
            return math.nan
        d = min(deltas)
        expected = (s[-1] - s[0]) / d + 1
        return max(0.0, 1.0 - len(s) / expected) if expected > 0 else math.nan

    def link_view(self) -> LinkView:
        return LinkView(
            up=self.link_up(),
            ever_up=self.ever_up,
            present=self.present,
            rtt_ms=self.rtt_ms,
            missed_step_fraction=self.missed_step_fraction(),
            since_telemetry_s=self.since_telemetry_s(),
            endpoint=self.endpoint,
        )

    def mode_view(self) -> ModeView:
        m = self.mode
        if m is None:
            return ModeView(recording=self.recording, log_file=self.log_file)
        return ModeView(
            m.mode or "unknown",
            m.reason,
            m.scenario,
            m.scenario_progress,
            m.failsafe_action,
            self.recording,
            self.log_file,
        )

    def _dof_control(self, dof: str) -> proto.DofControl | None:
        """The DOF's part of the newest control telemetry (None before any)."""
        c = self.control
        return next((d for d in c.dofs if d.dof == dof), None) if c is not None else None

    def dof_view(self, dof: str, max_points: int = 200) -> DofView:
        dc = self._dof_control(dof)
        if dc is None:
            return DofView(dof)
        tr = self._traces[dof]
        n = len(tr.t) if max_points > 0 else 0
        # lists once: indexing the middle of a deque is O(n) per access
        tt, rr, mm = (list(tr.t), list(tr.ref), list(tr.meas)) if n else ((), (), ())
        step = max(1, math.ceil(n / max_points)) if n else 1
        t0 = tt[-1] if n else 0.0
        idx = range(n - 1, -1, -step)
        ts = tuple(tt[i] - t0 for i in reversed(idx))
        ref = tuple(rr[i] for i in reversed(idx))
        meas = tuple(mm[i] for i in reversed(idx))
        d, mode = self.description, self.mode
        note = d.while_disarmed if d is not None and mode is not None and mode.mode == "disarmed" else ""
        return DofView(
            dof,
            dc.controller or "-",
            to_display(dof, dc.reference_position),
            to_display(dof, dc.measured_position),
            to_display(dof, dc.position_error),
            dc.tau_demand,
            dc.tau_applied,
            dc.saturated,
            dc.theta_f_norm,
            dc.g_hat,
            ts,
            ref,
            meas,
            note,
        )

    def controller_of(self, dof: str) -> str:
        return self.dof_view(dof, max_points=1).controller

    def reference_kind_of(self, dof: str) -> str:
        """What the DOF's reference prescribes, as the vehicle last said ("position" | "velocity"),
        "" before any control telemetry: an operator's new reference is in that quantity."""
        dc = self._dof_control(dof)
        return dc.reference_kind if dc is not None else ""

    def thruster_rows(self) -> tuple[ThrusterRow, ...]:
        if self.thrusters is None:
            return ()
        # thrust_setpoint_N: the thrust the vehicle commands after limits and mode (0 when disarmed); the
        # real vehicle has no thrust measurement, so thrust_applied_N stays 0 there and is not shown.
        return tuple(
            ThrusterRow(
                t.name, t.prop_speed_setpoint_rad_s, t.prop_speed_rad_s, t.thrust_setpoint_N, t.saturated, t.fault_bits
            )
            for t in self.thrusters.thrusters
        )

    def node_rows(self) -> tuple[NodeRow, ...]:
        if self.nodes is None:
            return ()
        return tuple(
            NodeRow(
                n.name, n.node_id, n.state, n.heartbeat_age_s, n.bad_frames, n.can_state or "error_active", n.bus_offs
            )
            for n in self.nodes.nodes
        )

    def control_stamp_ns(self) -> int:
        """Vehicle stamp of the control sample on screen (0 if none): the perf suite's telemetry age."""
        return int(self.control.stamp_ns) if self.control is not None else 0
