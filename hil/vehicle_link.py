"""The vehicle's end of the Zenoh link: telemetry out, operator commands in, presence, failsafe.

I/O edge only: builds protobuf messages from VehicleOutput, applies commands through
hil.operator under the control-loop lock. Failsafe (issue 4): when the station has been absent
for longer than `failsafe_s` while armed, the vehicle enters failsafe and stays there after the
link returns until the operator re-arms. Without a station (headless) failsafe is off.
What it changes on the vehicle (an applied command, the attach mode, failsafe) it keeps, once the
vehicle loop asks (``record_applied``), for the loop's input record (``take_applied``, each step,
under the lock: so each change is recorded with the step it took effect at; docs/replay.md).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

import zenoh

from drivers.link import keys
from drivers.link.commands import CommandServer
from drivers.link.config import LinkConfig, open_session
from drivers.link.fault_relay import forward_fault
from drivers.link.presence import PresenceWatcher, declare_presence
from drivers.link.telemetry import TelemetryPublisher
from drivers.proto import AppliedInput, VehicleSnapshot
from drivers.proto import events_pb2 as E
from drivers.proto import telemetry_pb2 as T
from hil import operator
from hil.telemetry import vehicle_messages


class VehicleLink:
    def __init__(
        self,
        vehicle_id: str,
        listen: str,
        station_mode: bool,
        telemetry_hz: float,
        control_period_s: float,
        failsafe_s: float = 1.0,
        security=None,
        scenario: str = "",
        failsafe_action: str = "hold_depth",
        config: dict | None = None,
        lease_ms: int = 500,
        world_timeout_s: float = 1.0,
        allow_lan: bool = False,
    ):
        self.vehicle_id = vehicle_id
        # wall clock of every stamp (SIL snapshot tests inject a fixed one); tap(kind, msg) sees every
        # message published (SIL tests read what the station would receive, without the network's timing)
        self.wall_ns: Callable[[], int] = time.time_ns
        self.tap: Callable[[str, object], None] | None = None
        self.lock = threading.RLock()
        self.vehicle = None
        self.station_mode = station_mode
        self.failsafe_s = failsafe_s
        self.failsafe_action = failsafe_action
        self.scenario = scenario
        self.lease_s = lease_ms / 1000.0
        self.world_timeout_s = world_timeout_s
        self.config = dict(config or {})  # static part of the snapshot's TOML (procs: from the Bench)
        self.port = None  # the vehicle loop's FramePort (BusStats), set by procs
        self.transport = ""
        self.control_period_s = control_period_s
        self.telemetry_hz = telemetry_hz
        self._scenario_start_s = 0.0
        self._scenario_s = float(self.config.get("scenario", {}).get("duration_s", 0.0) or 0.0)
        self._last: dict[str, object] = {}  # latest message per kind (snapshot)
        self._bus_every = max(1, round(1.0 / control_period_s))
        self._bus_prev: tuple[float, int] | None = None
        self._sim_time_s = 0.0
        eps = tuple(e for e in listen.split(",") if e)  # e.g. "tcp/127.0.0.1:A,udp/127.0.0.1:B"
        self.session = open_session(
            LinkConfig("vehicle", vehicle_id, listen=eps, security=security, lease_ms=lease_ms, allow_lan=allow_lan)
        )
        self.pub = TelemetryPublisher(self.session, vehicle_id)
        self.token = declare_presence(self.session, vehicle_id, "vehicle")
        self.station = PresenceWatcher(self.session, vehicle_id, "station")
        self.server = CommandServer(self.session, vehicle_id, self._handle)
        self.snapshots_served = 0
        self._config_q = self.session.declare_queryable(keys.key(vehicle_id, "config"), self._on_config, complete=True)
        self.every = max(1, round(1.0 / (telemetry_hz * control_period_s)))
        self._station_lost_at: float | None = None
        self._station_seen_at = time.monotonic()
        self._station_noticed_at = 0.0
        self._station_seen = False
        self.events: list[str] = []
        self._applied: list[AppliedInput] | None = None  # changes since the last step (record_applied)

    # -- what changed the vehicle, for the input record ------------------------------------------
    def record_applied(self) -> None:
        """Keep every change made to the vehicle from now on, until the loop takes it."""
        with self.lock:
            self._applied = []

    def take_applied(self) -> list[AppliedInput]:
        """The changes since the last call, in the order applied (call under ``lock``)."""
        a = self._applied
        if not a:
            return []
        self._applied = []
        return a

    def _applied_mode(self, mode: str, reason: str, failsafe_action: str = "") -> None:
        if self._applied is not None:
            self._applied.append(AppliedInput(mode=mode, reason=reason, failsafe_action=failsafe_action))

    # -- commands ----------------------------------------------------------------------------
    def _handle(self, cmd) -> tuple[bool, str]:
        kind = cmd.WhichOneof("kind")
        if kind is None:
            return False, "command has no kind"
        if kind == "inject_fault":
            return self._inject_fault(cmd)
        if kind == "marker":
            text = cmd.marker.text.strip()
            if not text or len(text) > 200 or not text.isprintable():
                return False, "marker text must be 1..200 printable characters"
            self._event(f"MARKER: {text}", source="station")
            return True, f"marker at t={self._sim_time_s:.2f} s"
        with self.lock:
            if self.vehicle is None:
                return False, "vehicle not running yet (waiting for the first CAN step)"
            now = self.vehicle.scenario_time_s  # where a started scenario begins (operator.apply_command)
            try:
                note, sc = operator.apply_command(self.vehicle, cmd)
            except operator.Rejected as err:
                return self._rejected(cmd, kind, str(err))
            except (ValueError, TypeError) as err:
                return self._rejected(cmd, kind, f"invalid {kind}: {err}")
            if kind == "start_scenario" and sc is not None:
                self.scenario, self._scenario_start_s, self._scenario_s = sc.name, now, sc.duration_s
            elif kind == "stop_scenario":
                self.scenario = ""
            if self._applied is not None:
                self._applied.append(AppliedInput(command=cmd))
        self._event(f"command {cmd.id} {kind}: {note}")
        if kind in ("arm", "disarm", "emergency_stop", "rearm", "start_scenario", "stop_scenario"):
            self._publish_mode()
        return True, note

    def _rejected(self, cmd, kind: str, reason: str) -> tuple[bool, str]:
        """Every command leaves an event, a rejected one too (the operator's reply says the same)."""
        self._event(f"command {cmd.id} {kind}: rejected ({reason})", severity="warning")
        return False, reason

    def _inject_fault(self, cmd) -> tuple[bool, str]:
        """Validated here, applied by the world (bench): the reply says applied only if it was."""
        from hil.faults import fault_command_spec  # pure validation (no plant)

        f = cmd.inject_fault
        try:
            fault_command_spec(f.node, f.kind, f.value, f.duration_s)
        except ValueError as err:
            return self._rejected(cmd, "inject_fault", str(err))
        applied, reason = forward_fault(self.session, self.vehicle_id, f, self.world_timeout_s)
        self._event(
            f"command {cmd.id} inject_fault {f.kind} on {f.node}: {'applied' if applied else 'rejected'} ({reason})",
            severity="info" if applied else "warning",
        )
        return applied, reason

    def _event(self, text: str, source: str = "vehicle", severity: str = "info") -> None:
        self.events.append(text)
        self._put(
            "events",
            E.Event(stamp_ns=self.wall_ns(), sim_time_s=self._sim_time_s, source=source, severity=severity, text=text),
        )

    def _put(self, kind: str, msg) -> None:
        if kind != "events":
            self._last[kind] = msg
        if self.tap is not None:
            self.tap(kind, msg)
        self.pub.put(kind, msg)

    def _mode_msg(self) -> T.Mode:
        v = self.vehicle
        progress = 0.0
        if self.scenario and self._scenario_s > 0 and v is not None:
            # the scenario's clock waits while disarmed (hil/vehicle.py): so does its progress
            progress = min(1.0, max(0.0, (v.scenario_time_s - self._scenario_start_s) / self._scenario_s))
        if v is None:
            return T.Mode(
                stamp_ns=self.wall_ns(),
                mode="disarmed" if self.station_mode else "armed",
                reason="waiting for the first CAN step",
                scenario=self.scenario,
                failsafe_action=self.failsafe_action,
            )
        return T.Mode(
            stamp_ns=self.wall_ns(),
            sim_time_s=self._sim_time_s,
            mode=v.mode,
            reason=v.mode_reason,
            scenario=self.scenario,
            scenario_progress=progress,
            failsafe_action=v.failsafe_action,
        )

    def _publish_mode(self) -> None:
        self._put("mode", self._mode_msg())

    # -- late joiner: snapshot of configuration and state ----------------------------------------
    def config_toml(self) -> str:
        """The configuration the vehicle runs now: the launch config plus the live controllers,
        gains and references per DOF (commands change them)."""
        cfg = dict(self.config)
        cfg["link"] = {
            "vehicle_id": self.vehicle_id,
            "station_mode": self.station_mode,
            "telemetry_hz": self.telemetry_hz,
            "control_period_s": self.control_period_s,
            "failsafe_s": self.failsafe_s,
            "failsafe_action": self.failsafe_action,
            "lease_ms": int(self.lease_s * 1000),
            "running_scenario": self.scenario,
        }
        v = self.vehicle
        if v is not None:
            cfg["vehicle"] = self.describe()
            live = {}
            for d, ch in v.pilot.channels.items():
                ctl = ch.controllers[ch.active]
                gains = {
                    g: float(getattr(ctl, a))
                    for g, a in (("Kp", "kp"), ("Ki", "ki"), ("lambda", "lam"), ("eta", "eta"), ("B", "B"))
                    if hasattr(ctl, a)
                }
                spec = ch.reference.spec
                live[d] = {
                    "controller": ch.active,
                    "gains": gains,
                    "reference": {
                        k: getattr(spec, k) for k in ("shape", "kind", "amplitude", "offset", "frequency_hz", "start_s")
                    },
                }
            cfg["live"] = live
        return to_toml(cfg)

    def describe(self) -> dict:
        """What a station needs to know about this vehicle (docs/station.md "One source"): its
        DOFs, controllers, reference shapes, Table 10 presets and scenarios it accepts, thrusters
        and their limit, and its CAN nodes (id and heartbeat period from the DBC)."""
        from hil import config as C
        from hil.controllers import NAMES as CONTROLLERS
        from hil.thrusters import DOF_THRUSTERS, NAMES

        v = self.vehicle
        return {
            "dofs": list(v.pilot.channels),
            "controllers": list(CONTROLLERS),
            "shapes": list(operator.SHAPES),
            "scenarios": C.scenario_names(),
            "thrust_max_N": float(v.pilot.alloc.thrust_max_N),
            "thrusters": list(NAMES),
            "while_disarmed": "refs held, scenario clock waits",  # hil/vehicle.py VehicleSoftware.step
            "dof_thrusters": {d: [NAMES[i] for i in ix] for d, ix in DOF_THRUSTERS.items()},
            "presets": [
                {"name": n, "dof": operator.PRESETS[n][0], "label": label}
                for n, label in operator.PRESET_LABELS.items()
            ],
            "nodes": [
                {"name": n, "node_id": v.node_ids.get(n, 0), "heartbeat_period_s": float(p)}
                for n, p in v.periods.items()
                if n in v.node_ids and n not in ("vehicle", "world")
            ],
        }

    def snapshot(self) -> VehicleSnapshot:
        with self.lock:
            snap = VehicleSnapshot(
                stamp_ns=self.wall_ns(),
                vehicle_id=self.vehicle_id,
                config_toml=self.config_toml(),
                software_version=_version(),
            )
            snap.mode.CopyFrom(self._mode_msg())
            for kind, field in (
                ("control", "control"),
                ("state", "state"),
                ("thrusters", "thrusters"),
                ("nodes", "nodes"),
                ("bus", "bus"),
            ):
                m = self._last.get(kind)
                if m is not None:
                    getattr(snap, field).CopyFrom(m)
        return snap

    def _on_config(self, query) -> None:
        snap = self.snapshot()
        self.snapshots_served += 1
        query.reply(query.key_expr, snap.SerializeToString(), encoding=_SNAP_ENCODING)

    # -- per control step ----------------------------------------------------------------
    def attach(self, vehicle) -> None:
        with self.lock:
            self.vehicle = vehicle
            vehicle.failsafe_action = self.failsafe_action
            mode = "disarmed" if self.station_mode else "armed"
            reason = "waiting for the operator" if self.station_mode else "headless run"
            vehicle.set_mode(mode, reason)
            self._applied_mode(mode, reason, self.failsafe_action)

    def on_step(self, k: int, out, n_steps: int, sim_time_s: float) -> None:
        v = self.vehicle
        self._sim_time_s = sim_time_s
        if self.station_mode:
            now = time.monotonic()
            if self.station.present:
                if self._station_lost_at is not None or not self._station_seen:
                    self._station_seen_at = now  # (re)arrival: never count a loss from before it
                self._station_seen = True
                self._station_lost_at = None
            elif self._station_lost_at is None:
                # a silent link is noticed one lease after it went silent: count from then
                noticed = self.station.last_change_s or now
                self._station_lost_at = max(self._station_seen_at, noticed - self.lease_s)
                self._station_noticed_at = noticed
            elif v.mode == "armed" and now - self._station_lost_at > self.failsafe_s:
                with self.lock:
                    v.set_mode("failsafe", f"station link lost for more than {self.failsafe_s:g} s")
                    self._applied_mode("failsafe", v.mode_reason)
                wall = self.wall_ns() / 1e9
                self._event(
                    f"FAILSAFE: {v.mode_reason}; action {v.failsafe_action} (wall {wall:.3f}: silent since "
                    f"{wall - (now - self._station_lost_at):.3f}, "
                    f"noticed {wall - (now - self._station_noticed_at):.3f})",
                    severity="warning",
                )
                self._publish_mode()
        if k % self._bus_every == 0 and self.port is not None:
            self._publish_bus(sim_time_s)
        if k % self.every:
            return
        # control, state, thrusters, nodes from the one builder the logs use too; mode from
        # _mode_msg (it knows the running scenario's progress)
        for kind, msg in vehicle_messages(v, out, k, n_steps, sim_time_s, self.wall_ns(), self.scenario):
            if kind != "mode":
                self._put(kind, msg)
        self._publish_mode()

    def _publish_bus(self, sim_time_s: float) -> None:
        p = self.port
        now, frames = time.monotonic(), p.received + p.sent
        load = 0.0
        if self._bus_prev is not None and now > self._bus_prev[0]:
            rate = (frames - self._bus_prev[1]) / (now - self._bus_prev[0])
            nominal = p.codec.nominal_rates_per_s()
            total = sum(nominal.values())
            if total > 0:  # the DBC's frame mix, scaled to the measured frame rate (rx + tx)
                load = p.codec.bus_load_percent(nominal) * rate / total
        self._bus_prev = (now, frames)
        self._put(
            "bus",
            T.BusStats(
                stamp_ns=self.wall_ns(),
                sim_time_s=sim_time_s,
                frames_rx=p.received,
                frames_tx=p.sent,
                bad_frames_by_kind={k: int(n) for k, n in p.bad.as_dict().items()},
                bus_load_percent=load,
                transport=self.transport,
            ),
        )

    def close(self) -> None:
        for c in (self.server, self.station, self.pub, self._config_q):
            try:
                c.close()
            except Exception:  # noqa: BLE001 - closing on the way out
                pass
        try:
            self.token.undeclare()
        except Exception:  # noqa: BLE001
            pass
        self.session.close()


_SNAP_ENCODING = zenoh.Encoding.APPLICATION_PROTOBUF.with_schema(VehicleSnapshot.DESCRIPTOR.full_name)


def bench_config(bench) -> dict:
    """The static part of the snapshot's TOML: what the vehicle was launched with."""
    return {
        "scenario": {**bench.scenario.model_dump(mode="json"), "file": str(getattr(bench, "scenario_path", "") or "")},
        "controllers": dict(bench.controllers),
        "seed": bench.seed,
        "controllers_config": bench.ctrl.model_dump(mode="json", by_alias=True),
    }


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("snorkel-hil")
    except Exception:  # noqa: BLE001 - not installed as a distribution
        return "dev"


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and not math.isfinite(v):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def to_toml(d: dict, prefix: str = "") -> str:
    """A small TOML writer for nested dicts of scalars and lists (None values left out)."""
    lines, tables = [], []
    for k, v in d.items():
        if v is None:
            continue
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, (list, tuple)) and v and all(isinstance(x, dict) for x in v):
            tables.append((k, list(v)))
        else:
            lines.append(f"{_key(k)} = {_toml_value(v)}")
    out = "\n".join(lines) + ("\n" if lines else "")
    for k, v in tables:
        name = f"{prefix}.{_key(k)}" if prefix else _key(k)
        if isinstance(v, list):
            for item in v:
                out += f"\n[[{name}]]\n" + to_toml(item, name)
        else:
            out += f"\n[{name}]\n" + to_toml(v, name)
    return out


def _key(k) -> str:
    k = str(k)
    return k if k and all(c.isalnum() or c in "-_" for c in k) else '"' + k.replace('"', '\\"') + '"'


__all__ = ["VehicleLink", "bench_config", "keys", "to_toml"]
