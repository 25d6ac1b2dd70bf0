"""A fake vehicle for tests and demos: real keys, real messages, made-up motion.

``FakeVehicle`` publishes VehicleState, Control, Thrusters (at ``rate_hz``),
NodeHealth (2 Hz), BusStats and Mode (1 Hz and on every change) on the keys of
docs/link.md, declares the vehicle's presence token, answers the late-joiner
config query, and serves commands with a ``CommandServer`` that applies arm,
disarm, e-stop, select controller, set reference, start/stop scenario, inject
fault, marker and re-arm to its own state, or rejects them with a reason and
changes nothing.  Mode rules as the real vehicle's (hil/operator.py, hil/vehicle_link.py):
e-stop disarms (thrust zero); armed with the station's presence gone for more than
``failsafe_s`` -> failsafe, left only by re-arm.  The motion is a first-order kinematic loop per DOF, not the
paper's plant; it exists so the station can be exercised without world and
vehicle processes.

    python -m station.fake_vehicle --vehicle demo --listen tcp/127.0.0.1:7447 [--rate 50]
"""
from __future__ import annotations

import argparse
import math
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drivers import proto
from drivers.link import keys
from drivers.link.commands import CommandServer, command_kind
from drivers.link.config import LinkConfig, open_session
from drivers.link.presence import PresenceWatcher, declare_presence
from drivers.link.telemetry import TelemetryPublisher
from station.model import CONTROLLERS, DOFS, PRESETS, SHAPES, VehicleModel

THRUSTERS = ("port", "stbd", "vfwd", "vaft")
NODES = (("thruster_port", 0x11), ("thruster_stbd", 0x12), ("thruster_vfwd", 0x13), ("thruster_vaft", 0x14),
         ("gyro", 0x21), ("hmr3000", 0x22), ("pressure", 0x23), ("dvl", 0x24))
FAULT_KINDS = ("dropout", "stuck", "bias", "noise", "thruster-fail")
SCENARIOS_DIR = Path(__file__).resolve().parents[1] / "configs" / "scenarios"
TAU_MAX = {"surge": 20.0, "heave": 20.0, "yaw": 4.0}
PROP_MAX_RAD_S = 300.0


def known_scenarios() -> tuple[str, ...]:
    return tuple(sorted(p.stem for p in SCENARIOS_DIR.glob("*.toml"))) or tuple(PRESETS)


@dataclass
class _Ref:
    kind: str = "position"
    shape: str = "constant"
    amplitude: float = 0.0
    offset: float = 0.0
    frequency_hz: float = 0.0
    t0: float = 0.0

    def value(self, t: float) -> float:
        tt = t - self.t0
        a, off, f = self.amplitude, self.offset, self.frequency_hz
        if self.shape == "constant":
            return off
        if self.shape == "step":
            return off + a
        ph = math.fmod(f * tt, 1.0)
        if self.shape == "square":
            return off + (a if ph < 0.5 else -a)
        if self.shape == "triangle":
            tri = 4 * ph if ph < 0.25 else (2 - 4 * ph if ph < 0.75 else 4 * ph - 4)
            return off + a * tri
        return off + a * math.sin(2 * math.pi * ph)


@dataclass
class _Dof:
    controller: str = "pi"
    x: float = 0.0
    v: float = 0.0
    x_ref: float = 0.0
    v_ref: float = 0.0
    tau: float = 0.0
    tau_demand: float = 0.0
    theta_f: float = 0.0
    ref: _Ref | None = None


class FakeVehicle:
    """See the module docstring.  ``start()`` runs the publisher thread; ``stop()`` ends it and all it opened.

    Give either an open ``session`` (the caller closes it) or ``listen`` endpoints (opened and closed here).
    """

    def __init__(self, vehicle_id: str, *, session: Any = None, listen: tuple[str, ...] = (),
                 rate_hz: float = 50.0, start_armed: bool = False, failsafe_s: float | None = 1.0) -> None:
        self.vehicle_id = vehicle_id
        self.rate_hz = rate_hz
        self._own_session = session is None
        self._session = session if session is not None else open_session(
            LinkConfig("vehicle", vehicle_id, listen=listen))
        self._lock = threading.Lock()
        self.mode = "armed" if start_armed else "disarmed"
        self.reason = "started armed" if start_armed else "waiting for the operator"
        self.scenario = ""
        self.scenario_t0 = 0.0
        self.scenario_duration_s = 160.0
        self.faults: dict[str, float] = {}   # node -> sim time the fault ends
        self.dofs = {d: _Dof() for d in DOFS}
        self.dofs["heave"].x = self.dofs["heave"].x_ref = 1.0
        self.dofs["heave"].ref = _Ref(offset=1.0)
        self.dofs["yaw"].ref = _Ref()
        self.dofs["surge"].ref = _Ref()
        self.t = 0.0
        self.step = 0
        self.frames = 0
        self.markers: list[str] = []
        self._mode_dirty = True
        self._stop = threading.Event()
        self._pub = TelemetryPublisher(self._session, vehicle_id)
        self._token = declare_presence(self._session, vehicle_id, "vehicle")
        self._server = CommandServer(self._session, vehicle_id, self.handle)
        self._config_q = self._session.declare_queryable(keys.key(vehicle_id, "config"), self._on_config)
        # like the real vehicle (hil/vehicle_link.py): armed and the station gone > failsafe_s -> failsafe
        self.failsafe_s = failsafe_s
        self._station = PresenceWatcher(self._session, vehicle_id, "station")
        self._station_lost_at: float | None = None
        self._station_seen = False
        self._thread = threading.Thread(target=self._run, name=f"fake-vehicle-{vehicle_id}", daemon=True)
        self.failure: BaseException | None = None

    # ---- lifecycle -----------------------------------------------------------------------------

    def start(self) -> "FakeVehicle":
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(5.0)
        for fn in (self._server.close, self._config_q.undeclare, self._station.close, self._token.undeclare,
                   self._pub.close):
            try:
                fn()
            except Exception:  # noqa: BLE001 - already closed by a session close
                pass
        if self._own_session:
            self._session.close()

    def __enter__(self) -> "FakeVehicle":
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        self.stop()

    def check(self) -> None:
        self._server.check()
        if self.failure is not None:
            raise RuntimeError(f"fake vehicle failed: {self.failure}") from self.failure

    # ---- commands ----------------------------------------------------------------------------------

    def handle(self, cmd: proto.Command) -> tuple[bool, str]:
        """Apply ``cmd`` or reject it with a reason, changing nothing."""
        kind = command_kind(cmd)
        with self._lock:
            ok, why = self._apply(kind, cmd)
            if ok:
                self._mode_dirty = True
        self._event("info" if ok else "warning", f"{kind}: {'applied' if ok else 'rejected: ' + why}")
        return ok, why

    def _apply(self, kind: str, cmd: proto.Command) -> tuple[bool, str]:
        if kind == "emergency_stop":   # like the real vehicle (hil/operator.py): disarm, thrust zero
            self._set_mode("disarmed", "emergency stop")
            for d in self.dofs.values():
                d.tau = d.tau_demand = 0.0
            return True, "thrust zeroed"
        if kind == "arm":
            if self.mode == "failsafe":
                return False, "in failsafe: re-arm first"
            if self.mode == "armed":
                return False, "already armed"
            self._set_mode("armed", "operator")
            return True, ""
        if kind == "disarm":
            if self.mode == "disarmed":
                return False, "already disarmed"
            self._set_mode("disarmed", "operator")
            return True, ""
        if kind == "rearm":
            if self.mode != "failsafe":
                return False, f"not in failsafe (mode {self.mode})"
            self._set_mode("armed", "re-armed by the operator")
            return True, ""
        if kind == "select_controller":
            sc = cmd.select_controller
            if sc.dof not in self.dofs:
                return False, f"unknown dof {sc.dof!r}: expected one of {', '.join(DOFS)}"
            if sc.controller not in CONTROLLERS:
                return False, f"unknown controller {sc.controller!r}: expected one of {', '.join(CONTROLLERS)}"
            self.dofs[sc.dof].controller = sc.controller
            self.dofs[sc.dof].theta_f = 0.0
            return True, ""
        if kind == "set_reference":
            return self._set_reference(cmd.set_reference)
        if kind == "start_scenario":
            name = cmd.start_scenario.name
            if name not in known_scenarios():
                return False, f"unknown scenario {name!r}"
            if self.mode != "armed":
                return False, f"vehicle is {self.mode}: arm first"
            self.scenario, self.scenario_t0 = name, self.t
            if name in PRESETS:
                self._set_reference(proto.SetReference(preset=name))
            return True, ""
        if kind == "stop_scenario":
            if not self.scenario:
                return False, "no scenario running"
            self.scenario = ""
            return True, ""
        if kind == "inject_fault":
            f = cmd.inject_fault
            names = [n for n, _ in NODES]
            if f.node not in names:
                return False, f"unknown node {f.node!r}"
            if f.kind not in FAULT_KINDS:
                return False, f"unknown fault kind {f.kind!r}: expected one of {', '.join(FAULT_KINDS)}"
            if f.duration_s <= 0:
                return False, f"duration_s must be > 0, got {f.duration_s:g}"
            self.faults[f.node] = self.t + f.duration_s
            return True, ""
        if kind == "marker":
            self.markers.append(cmd.marker.text)
            return True, ""
        return False, f"{kind} is not supported by the fake vehicle"

    def _set_reference(self, sr: proto.SetReference) -> tuple[bool, str]:
        if sr.preset:
            p = PRESETS.get(sr.preset)
            if p is None:
                return False, f"unknown preset {sr.preset!r}: expected one of {', '.join(PRESETS)}"
            if sr.dof and sr.dof != p.dof:
                return False, f"preset {p.name} is for {p.dof}, not {sr.dof}"
            ref = _Ref(p.kind, p.shape, p.amplitude, p.offset, p.frequency_hz, self.t)
            dof = p.dof
        else:
            if sr.dof not in self.dofs:
                return False, f"unknown dof {sr.dof!r}: expected one of {', '.join(DOFS)}"
            if sr.shape not in SHAPES:
                return False, f"unknown shape {sr.shape!r}: expected one of {', '.join(SHAPES)}"
            if not all(math.isfinite(v) for v in (sr.amplitude, sr.offset, sr.frequency_hz)):
                return False, "amplitude, offset and frequency must be finite"
            if sr.frequency_hz < 0 or sr.frequency_hz > 1.0:
                return False, f"frequency_hz must be in 0..1, got {sr.frequency_hz:g}"
            if sr.dof == "heave" and not 0.0 <= sr.offset - abs(sr.amplitude) and sr.shape != "constant":
                return False, "depth reference would go above the surface"
            ref = _Ref("position", sr.shape, sr.amplitude, sr.offset, sr.frequency_hz, self.t)
            dof = sr.dof
        self.dofs[dof].ref = ref
        return True, f"{dof} reference set"

    def _set_mode(self, mode: str, reason: str) -> None:
        self.mode, self.reason = mode, reason

    # ---- simulation and publishing -------------------------------------------------------------

    def _run(self) -> None:
        try:
            dt = 1.0 / self.rate_hz
            next_t = time.monotonic()
            k = 0
            while not self._stop.is_set():
                with self._lock:
                    self._watch_station()
                    self._sim(dt)
                    msgs = self._telemetry(k)
                for kind, msg in msgs:
                    self._pub.put(kind, msg)
                k += 1
                next_t += dt
                delay = next_t - time.monotonic()
                if delay < -1.0:
                    next_t = time.monotonic()
                self._stop.wait(max(0.0, delay))
        except BaseException as err:  # noqa: BLE001 - reported by check()
            self.failure = err

    def _watch_station(self) -> None:
        if self.failsafe_s is None:
            return
        now = time.monotonic()
        if self._station.present:
            self._station_lost_at = None
            self._station_seen = True
        elif not self._station_seen:   # started armed (perf, demo): no failsafe before any station came
            return
        elif self._station_lost_at is None:
            self._station_lost_at = now
        elif self.mode == "armed" and now - self._station_lost_at > self.failsafe_s:
            self._set_mode("failsafe", f"station link lost for more than {self.failsafe_s:g} s")
            self._mode_dirty = True

    def _sim(self, dt: float) -> None:
        self.t += dt
        self.step += 1
        armed = self.mode == "armed"
        for name, d in self.dofs.items():
            ref = d.ref or _Ref()
            if ref.kind == "velocity":
                d.v_ref = ref.value(self.t)
                d.x_ref += d.v_ref * dt
            else:
                x_new = ref.value(self.t)
                d.v_ref = (x_new - d.x_ref) / dt if self.step > 1 else 0.0
                d.x_ref = x_new
            gain = {"pi": 1.0, "sm": 1.5, "afsm": 2.0, "afsm-aw": 2.0}[d.controller]
            v_cmd = gain * (d.x_ref - d.x) + (d.v_ref if ref.kind == "velocity" else 0.0)
            d.tau_demand = 8.0 * (v_cmd - d.v) if armed else 0.0
            lim = TAU_MAX[name]
            d.tau = max(-lim, min(lim, d.tau_demand))
            d.v += (d.tau / 10.0 - 0.5 * d.v) * dt * 5.0
            d.x += d.v * dt
            if d.controller.startswith("afsm") and armed:
                d.theta_f = min(5.0, d.theta_f + abs(d.x_ref - d.x) * dt)
        if self.scenario and self.t - self.scenario_t0 >= self.scenario_duration_s:
            self.scenario = ""
            self._mode_dirty = True
        for node, end in list(self.faults.items()):
            if self.t >= end:
                del self.faults[node]

    def _telemetry(self, k: int) -> list[tuple[str, Any]]:
        now = time.time_ns()
        t = self.t
        y, h, s = self.dofs["yaw"], self.dofs["heave"], self.dofs["surge"]
        out: list[tuple[str, Any]] = [
            ("state", proto.VehicleState(stamp_ns=now, sim_time_s=t, u_m_s=s.v, w_m_s=h.v, r_rad_s=y.v,
                                         depth_m=h.x, heading_rad=math.atan2(math.sin(y.x), math.cos(y.x)),
                                         yaw_unwrapped_rad=y.x, x_m=s.x)),
            ("control", proto.Control(stamp_ns=now, sim_time_s=t, step=self.step, dofs=[
                proto.DofControl(dof=n, controller=d.controller, reference_position=d.x_ref,
                                 reference_velocity=d.v_ref, measured_position=d.x, measured_velocity=d.v,
                                 position_error=d.x_ref - d.x, velocity_error=d.v_ref - d.v,
                                 tau_demand=d.tau_demand, tau_applied=d.tau,
                                 saturated=abs(d.tau_demand) > TAU_MAX[n],
                                 g_hat=1.0 if d.controller.startswith("afsm") else 0.0,
                                 theta_f_norm=d.theta_f)
                for n, d in self.dofs.items()])),
        ]
        alloc = {"port": s.tau / 2 + y.tau, "stbd": s.tau / 2 - y.tau, "vfwd": h.tau / 2, "vaft": h.tau / 2}
        ths = []
        for name in THRUSTERS:
            thrust = alloc[name]
            failed = f"thruster_{name}" in self.faults
            sp = max(-PROP_MAX_RAD_S, min(PROP_MAX_RAD_S, 20.0 * thrust))
            ths.append(proto.Thruster(name=name, thrust_setpoint_N=thrust, thrust_applied_N=0.0 if failed else thrust,
                                      prop_speed_setpoint_rad_s=sp, prop_speed_rad_s=0.0 if failed else sp * 0.98,
                                      current_A=abs(thrust) * 0.3, saturated=abs(20.0 * thrust) > PROP_MAX_RAD_S,
                                      fault_bits=1 if failed else 0))
        out.append(("thrusters", proto.Thrusters(stamp_ns=now, sim_time_s=t, thrusters=ths)))
        every = max(1, round(self.rate_hz))
        if k % max(1, every // 2) == 0:
            out.append(("nodes", proto.NodeHealth(stamp_ns=now, sim_time_s=t, nodes=[
                proto.Node(name=n, node_id=i, state="fault" if n in self.faults else "ok",
                           heartbeat_age_s=0.05 + 0.01 * (i % 5)) for n, i in NODES])))
        if k % every == 0:
            self.frames += 40 * every
            out.append(("bus", proto.BusStats(stamp_ns=now, sim_time_s=t, frames_rx=self.frames,
                                              frames_tx=self.frames // 2, bus_load_percent=12.5, transport="fake")))
        if k % every == 0 or self._mode_dirty:
            self._mode_dirty = False
            prog = min(1.0, (t - self.scenario_t0) / self.scenario_duration_s) if self.scenario else 0.0
            out.append(("mode", proto.Mode(stamp_ns=now, sim_time_s=t, mode=self.mode, reason=self.reason,
                                           scenario=self.scenario, scenario_progress=prog,
                                           failsafe_action="zero-horizontal")))
        return out

    def _event(self, severity: str, text: str) -> None:
        try:
            self._pub.put("events", proto.Event(stamp_ns=time.time_ns(), sim_time_s=self.t, source="vehicle",
                                                severity=severity, text=text))
        except Exception:  # noqa: BLE001 - publishing while closing
            pass

    def _on_config(self, query: Any) -> None:
        with self._lock:
            snap = proto.VehicleSnapshot(stamp_ns=time.time_ns(), vehicle_id=self.vehicle_id,
                                         software_version="fake-vehicle",
                                         mode=proto.Mode(stamp_ns=time.time_ns(), sim_time_s=self.t, mode=self.mode,
                                                         reason=self.reason, scenario=self.scenario))
        query.reply(keys.key(self.vehicle_id, "config"), snap.SerializeToString())


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m station.fake_vehicle", description=__doc__.splitlines()[0])
    p.add_argument("--vehicle", required=True)
    p.add_argument("--listen", required=True)
    p.add_argument("--rate", type=float, default=50.0)
    p.add_argument("--armed", action="store_true")
    args = p.parse_args(argv)
    fv = FakeVehicle(args.vehicle, listen=(args.listen,), rate_hz=args.rate, start_armed=args.armed).start()
    print(f"fake vehicle {args.vehicle} on {args.listen} at {args.rate:g} Hz", flush=True)
    try:
        while True:
            time.sleep(0.5)
            fv.check()
    except KeyboardInterrupt:
        return 0
    finally:
        fv.stop()


if __name__ == "__main__":
    raise SystemExit(main())


def demo_model(state: str = "armed", vehicle_id: str = "demo") -> "VehicleModel":
    """A ``VehicleModel`` filled with deterministic fake telemetry (snapshot tests, docs/station.svg).

    ``state``: "disarmed", "armed" (yaw on AFSM following the paper-5.2 square, heave saturating)
    or "link-lost" (as armed, then the presence token gone and telemetry 2.5 s old).
    """
    from station.model import VehicleModel

    clock = [1000.0]
    model = VehicleModel(vehicle_id, clock=lambda: clock[0], wall=lambda: 1_700_000_000.0)
    model.endpoint = "tcp/127.0.0.1:7448"
    model.presence(True)
    armed = state != "disarmed"
    stamp = 1_700_000_000_000_000_000
    ref = _Ref("position", "square", 50 * math.pi / 180, 70 * math.pi / 180, 0.025, 0.0)
    x = 70 * math.pi / 180
    depth = 1.0
    n = 300
    for k in range(n):
        t = 10.0 + 0.1 * k
        xr = ref.value(t) if armed else 70 * math.pi / 180
        x += (xr - x) * (0.08 if armed else 0.0)
        dr = 1.0 + (0.3 if armed and math.fmod(t, 40.0) < 20 else 0.0)
        depth += (dr - depth) * 0.05
        sat = armed and abs(xr - x) > 0.3
        dofs = [
            proto.DofControl(dof="surge", controller="pi", reference_position=0.0, measured_position=0.01 * math.sin(t),
                             position_error=-0.01 * math.sin(t), tau_demand=0.2 * math.sin(t) if armed else 0.0,
                             tau_applied=0.2 * math.sin(t) if armed else 0.0),
            proto.DofControl(dof="heave", controller="sm", reference_position=dr, measured_position=depth,
                             position_error=dr - depth, tau_demand=(dr - depth) * 40 if armed else 0.0,
                             tau_applied=max(-8.0, min(8.0, (dr - depth) * 40)) if armed else 0.0,
                             saturated=armed and abs(dr - depth) * 40 > 8.0),
            proto.DofControl(dof="yaw", controller="afsm" if armed else "pi", reference_position=xr,
                             measured_position=x, position_error=xr - x,
                             tau_demand=(xr - x) * 6 if armed else 0.0,
                             tau_applied=max(-2.0, min(2.0, (xr - x) * 6)) if armed else 0.0, saturated=sat,
                             g_hat=1.12 if armed else 0.0, theta_f_norm=0.01 * k if armed else 0.0),
        ]
        clock[0] = 1000.0 + 0.1 * k
        model.apply("control", proto.Control(stamp_ns=stamp + k * 100_000_000, sim_time_s=t, step=10 * k, dofs=dofs))
    thr = [(n_, 120.0 if armed else 0.0, 117.5 if armed else 0.0) for n_ in THRUSTERS]
    model.apply("thrusters", proto.Thrusters(stamp_ns=stamp, sim_time_s=40.0, thrusters=[
        proto.Thruster(name=n_, prop_speed_setpoint_rad_s=sp * (1 if i % 2 else -1), prop_speed_rad_s=m * (1 if i % 2 else -1),
                       thrust_setpoint_N=sp / 20 * (1 if i % 2 else -1), thrust_applied_N=sp / 20, saturated=armed and n_ == "port", fault_bits=4 if armed and n_ == "vaft" else 0)
        for i, (n_, sp, m) in enumerate(thr)]))
    states = {"gyro": "stale", "dvl": "lost", "thruster_vaft": "fault"} if armed else {}
    model.apply("nodes", proto.NodeHealth(stamp_ns=stamp, nodes=[
        proto.Node(name=nm, node_id=i, state=states.get(nm, "ok"),
                   heartbeat_age_s={"stale": 0.45, "lost": 2.3}.get(states.get(nm, "ok"), 0.05), bad_frames=0)
        for nm, i in NODES]))
    model.apply("mode", proto.Mode(stamp_ns=stamp, mode="armed" if armed else "disarmed",
                                   reason="operator" if armed else "waiting for the operator",
                                   scenario="paper-5.2-square" if armed else "", scenario_progress=0.25 if armed else 0.0))
    model.command_sent("arm")
    model.command_done("arm", True, "", 3.2)
    model.command_sent("select_controller(dof=yaw, controller=afsm)")
    model.command_done("select_controller(dof=yaw, controller=afsm)", True, "", 2.9)
    model.command_sent("arm")
    model.command_done("arm", False, "already armed", 2.7)
    if armed:
        model.set_recording(True, "logs/station-demo-20231114-221320.mcap")
    if state == "link-lost":
        model.presence(False)
        clock[0] += 2.5
    return model
