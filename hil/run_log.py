"""Run logs (issue 6): what every run writes to MCAP, the same channels and messages for every
transport, so one reader (drivers.logread, hil.log_metrics, station.review) serves them all.
The processes of a recorded bus run (world, vehicle, tether, the station's recorder) are started
by hil/bench_run.py; this module only builds what goes into a log.

Channels (topics are the link keys ``snorkel/<vehicle-id>/<kind>``, drivers.link.keys):

- ``control``, ``state``, ``thrusters``, ``nodes``, ``mode`` (vehicle telemetry; messages built
  like hil.vehicle_link.VehicleLink.on_step), ``events``;
- ``truth`` (``snorkel.TruthState``, the world's true state at every control instant, float64,
  simulated time in ``sim_time_s``);
- ``can`` (``snorkel.CanFrame``, every frame the vehicle sent (tx) or received (rx): raw id and
  data, bus timestamp, and its DBC decoding), what ``snorkel-hil log export-can`` reads;
- ``vehicle_input`` (``snorkel.VehicleInput``, bus runs: the vehicle loop's own inputs, one record
  per control step and per stall, resync or late SYNC, numbered in one sequence with ``can``;
  hil.transport.input_record; what replay drives the software from, docs/replay.md).

Metadata records: ``run`` (what hil.log_metrics needs: scenario, controller, controllers,
transport, adaptation_window_s, position_kind_<dof>, thrust_max_N, control_period_s, seed,
plant, vehicle_id, n_steps), ``run_end`` (written when the run ends: wall_s, bus_frames, steps),
``truth_profile``, ``versions``, ``git``, ``configs`` (sha256 per file); ``run_end`` of a bus run
also has ``vehicle_bad_frames`` (JSON: kind -> frames the vehicle counted as bad); every config file used
is attached (``application/toml``; the DBC as text/plain).

Who writes what:

- inproc (`run --log`): :class:`InprocLog`, directly from the in-process loop
  (hil.runner.run_inproc hooks); log times are ``t0 + simulated time`` (the run is faster than
  real time; the log then plays back at the run's own pace).
- bus runs (`run --transport lockstep|realtime --log`, `bench`): ``hil.bench_run.RecordedBusRun``.
  The station's recorder (`snorkel-hil record`, a process) subscribes the telemetry (through the
  tether) and the truth (the world connects to the recorder's own listen endpoint: bench side,
  never through the vehicle); this module gives it the run's metadata and config files.  With
  ``secrets`` (``bench``'s default) the vehicle, tether and fault endpoints are TLS with usrpwd and
  the vehicle's ACL; the recorder is the station user and its truth endpoint accepts only the world
  user (docs/link.md "What `snorkel-hil bench` uses").  The vehicle process records its CAN frames
  itself into ``<log stem>.can.mcap`` (:class:`CanTap`, a RecorderQueue: a few microseconds per
  frame in the control loop, no network, independent of the tether's bandwidth), the TUI's station
  process the operator's commands into ``<log stem>.station.mcap``; when the run ends the parts are
  joined into LOG with drivers.logread.merge.

Failures: a log that cannot be opened (unwritable folder, full disk) prints one ``error:`` line
on stderr and the run goes on without it; a write error later prints one line and the rest of
the run is not recorded (the partial file can be repaired with ``snorkel-hil log recover``).
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from drivers.link import keys
from drivers.proto import can_pb2, truth_pb2
from hil.config import CONFIG_DIR, DOFS
from hil.errors import LogError
from hil.telemetry import vehicle_messages
from hil.thrusters import NAMES

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = (
    "snorkel-hil",
    "mcap",
    "mcap-protobuf-support",
    "protobuf",
    "eclipse-zenoh",
    "python-can",
    "numpy",
    "pydantic",
    "rerun-sdk",
)


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


# ---- messages ---------------------------------------------------------------------------------


def truth_message(s: Any, stamp_ns: int) -> truth_pb2.TruthState:
    """A hil.world.TruthSample as TruthState (every field)."""
    st = s.state
    msg = truth_pb2.TruthState(
        stamp_ns=stamp_ns,
        sim_time_s=s.t_s,
        x_m=st.x,
        y_m=st.y,
        depth_m=st.depth,
        heading_rad=st.heading_rad,
        yaw_unwrapped_rad=st.psi,
        u_m_s=st.u,
        v_m_s=st.v,
        w_m_s=st.w,
        r_rad_s=st.r,
        prop_speed_rad_s=list(st.omega),
        thrust_N=list(s.thrust_N),
        thruster_names=list(NAMES),
        surge_distance_m=s.surge_distance_m,
    )
    c = s.contact
    msg.contact["surface"] = bool(c.surface)
    msg.contact["floor"] = bool(c.floor)
    msg.contact["wall"] = bool(c.wall)
    return msg


def can_frame(
    codec: Any, arbitration_id: int, data: bytes, stamp_ns: int, direction: str, bus: str, is_extended_id: bool = False
) -> can_pb2.CanFrame:
    """One CAN frame, raw and decoded with the DBC ('' / no signals when it does not decode)."""
    msg = can_pb2.CanFrame(
        stamp_ns=stamp_ns,
        arbitration_id=arbitration_id,
        data=bytes(data),
        direction=direction,
        bus=bus,
        is_extended_id=is_extended_id,
    )
    if not is_extended_id:
        try:
            name, sig = codec.decode(arbitration_id, bytes(data))
        except Exception:  # noqa: BLE001 - a bad frame is recorded raw, undecoded
            return msg
        msg.message_name = name
        for k, x in sig.items():
            msg.decoded[k] = float(x)
    return msg


# ---- metadata ---------------------------------------------------------------------------------


def controller_name(bench: Any) -> str:
    """The `controller` of `run --json` (hil.runner.result_json)."""
    ctl = bench.controllers
    return ctl[bench.scenario.test_dof] if len(set(ctl.values())) > 1 else ctl["yaw"]


def config_paths(bench: Any) -> list[Path]:
    """Every config file a run of `bench` was built from."""
    from hil import config as C

    paths = [CONFIG_DIR / f for f in ("vehicle.toml", "thrusters.toml", "sensors.toml", "controllers.toml")]
    try:
        paths.append(C.resolve("plants", bench.plant_ref or bench.scenario.plant))
    except Exception:  # noqa: BLE001 - a plant given as an object: nothing to attach
        pass
    if getattr(bench, "scenario_path", None):
        paths.append(Path(bench.scenario_path))
    paths.append(CONFIG_DIR / "can" / "snorkel.dbc")
    return [p for p in paths if p.exists()]


def versions() -> dict[str, str]:
    from importlib import metadata as md

    out = {
        "python": sys.version.split()[0],
        "python_implementation": platform.python_implementation(),
        "platform": platform.platform(),
    }
    for p in PACKAGES:
        try:
            out[p] = md.version(p)
        except md.PackageNotFoundError:
            out[p] = "not installed"
    return out


def git_revision() -> dict[str, str]:
    def git(*a: str) -> str:
        return subprocess.run(
            ["git", *a], cwd=ROOT, capture_output=True, text=True, timeout=5, check=True
        ).stdout.rstrip("\n")

    try:
        rev = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return {"revision": "unknown", "dirty": "unknown"}
    return {
        "revision": rev.strip(),
        "dirty": "true" if dirty.strip() else "false",
        "dirty_files": ",".join(line[3:] for line in dirty.splitlines())[:4000],
    }


def run_metadata(bench: Any, transport: str, vehicle_id: str) -> dict[str, dict[str, str]]:
    refs = bench.references()
    run = {
        "scenario": bench.scenario.name,
        "controller": controller_name(bench),
        "controllers": json.dumps(bench.controllers),
        "transport": transport,
        "adaptation_window_s": repr(float(bench.scenario.adaptation_window_s)),
        "thrust_max_N": repr(float(bench.thrusters.thrust_max_N)),
        "control_period_s": repr(float(bench.ctrl.control_period_s)),
        "seed": str(bench.seed),
        "plant": bench.truth.name,
        "vehicle_id": vehicle_id,
        "n_steps": str(bench.n_steps),
        "duration_s": repr(float(bench.scenario.duration_s)),
        "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    for d in DOFS:
        run[f"position_kind_{d}"] = refs[d].kind
    configs = {}
    for p in config_paths(bench):
        configs[_rel(p)] = "sha256:" + hashlib.sha256(p.read_bytes()).hexdigest()
    truth = {"name": bench.truth.name, "json": bench.truth.model_dump_json()}
    return {
        "run": run,
        "truth_profile": truth,
        "scenario": {"name": bench.scenario.name, "json": bench.scenario.model_dump_json()},
        "versions": versions(),
        "git": git_revision(),
        "configs": configs,
    }


def _rel(p: Path) -> str:
    try:
        return str(p.resolve().relative_to(ROOT))
    except ValueError:
        return str(p)


def run_end(info: dict, steps: int) -> dict[str, str]:
    out = {"wall_s": repr(float(info["wall_s"])), "steps": str(steps)}
    if "bus_frames" in info:
        out["bus_frames"] = str(int(info["bus_frames"]))
    vehicle = info.get("stats", {}).get("vehicle", {})
    bad = vehicle.get("bad_frames")
    if bad is not None:  # what the vehicle counted as bad, per kind (replay compares its own count)
        out["vehicle_bad_frames"] = json.dumps({k: int(n) for k, n in bad.items() if n}, sort_keys=True)
    published = vehicle.get("telemetry_published")
    if published is not None:  # beside the log's own counts, what did not arrive (hil/log_telemetry.py)
        out["telemetry_published"] = json.dumps({k: int(n) for k, n in published.items()}, sort_keys=True)
    return out


def attach_paths(bench: Any) -> list[dict[str, str]]:
    """Every config file of the run as an attachment: name (path from the repo root), path, media type."""
    return [
        {"name": _rel(p), "path": str(p), "media_type": "application/toml" if p.suffix == ".toml" else "text/plain"}
        for p in config_paths(bench)
    ]


def attach_configs(q: Any, bench: Any) -> None:
    for a in attach_paths(bench):
        q.add_attachment(a["name"], Path(a["path"]).read_bytes(), a["media_type"])


def open_queue(path: str | os.PathLike[str], metadata: dict[str, dict[str, str]] | None, what: str) -> Any:
    """A RecorderQueue on `path`, or None (one `error:` line on stderr) when it cannot be opened.
    A later write error is reported once on stderr; the caller's loop is never stopped."""
    from drivers.recorder import Recorder, RecorderQueue

    def failed(err: LogError) -> None:
        _say(f"error: {err}; the {what} goes on without recording")

    try:
        return RecorderQueue(Recorder(path, metadata=metadata, on_error=failed))
    except LogError as err:
        _say(f"error: {err}; the {what} goes on without a log")
        return None


def can_log_path(log: str | os.PathLike[str]) -> Path:
    p = Path(log)
    return p.with_name(p.stem + ".can.mcap")


# ---- inproc ------------------------------------------------------------------------------------


class InprocLog:
    """Records an in-process run (hil.runner.run_inproc(on_output=..., on_frame=...))."""

    def __init__(self, bench: Any, path: str | os.PathLike[str], vehicle_id: str | None = None) -> None:
        from drivers.link.loopback import unique_vehicle_id

        self.bench = bench
        self.path = Path(path)
        self.vehicle_id = vehicle_id or unique_vehicle_id("run")
        self.topics = {
            k: keys.key(self.vehicle_id, k)
            for k in ("control", "state", "thrusters", "nodes", "mode", "truth", "can", "events")
        }
        self.t0 = time.time_ns()
        self.n_steps = bench.n_steps
        self.steps = 0
        self.queue = open_queue(path, run_metadata(bench, "inproc", self.vehicle_id), "run")
        if self.queue is not None:
            attach_configs(self.queue, bench)
        from drivers.can_codec import CanCodec

        self.codec = CanCodec()

    @property
    def ok(self) -> bool:
        return self.queue is not None and self.queue.error is None

    def on_output(self, k: int, truth: Any, vehicle: Any, out: Any) -> None:
        q = self.queue
        if q is None:
            return
        t = truth.t_s
        ns = self.t0 + round(t * 1e9)
        q.put(self.topics["truth"], truth_message(truth, ns), ns)
        for kind, msg in vehicle_messages(vehicle, out, k, self.n_steps, t, ns, self.bench.scenario.name):
            q.put(self.topics[kind], msg, ns)
        self.steps = k + 1

    def on_frame(self, frame_id: int, data: bytes, t_s: float, direction: str) -> None:
        if self.queue is not None:
            ns = self.t0 + round(t_s * 1e9)
            self.queue.put(self.topics["can"], can_frame(self.codec, frame_id, data, ns, direction, "inproc"), ns)

    def close(self, info: dict | None = None) -> None:
        if self.queue is None:
            return
        if info is not None:
            self.queue.add_metadata("run_end", run_end(info, self.steps))
        self.queue.close()


# ---- vehicle process: its CAN frames -------------------------------------------------------------


INPUT_CHANNEL = "vehicle_input"  # snorkel/<vehicle-id>/vehicle_input: a log channel, never on the link


class CanTap:
    """Records every frame a bus handle sends and receives into its own MCAP (a RecorderQueue:
    serialization in the loop, file I/O in the queue's thread). Patches the handle's
    ``send_frame`` and ``recv`` in place, so reopen and the udp hooks keep working.
    :meth:`input_recorder` writes the loop's input record into the same file and sequence."""

    def __init__(self, handle: Any, codec: Any, path: str | os.PathLike[str], vehicle_id: str, bus: str) -> None:
        self.topic = keys.key(vehicle_id, "can")
        self.input_topic = f"{keys.root(vehicle_id)}/{INPUT_CHANNEL}"
        self.codec = codec
        self.bus = bus
        self.frames = 0
        self.queue = open_queue(path, {"can": {"vehicle_id": vehicle_id, "bus": bus, "side": "vehicle"}}, "vehicle")
        if self.queue is None:
            return
        send, recv = handle.send_frame, handle.recv

        def send_frame(frame_id: int, data: bytes, *a: Any, **kw: Any) -> Any:
            r = send(frame_id, data, *a, **kw)
            self._put(frame_id, data, time.time_ns(), "tx", False)
            return r

        def recv_frame(*a: Any, **kw: Any) -> Any:
            msg = recv(*a, **kw)
            if msg is not None and not msg.is_error_frame:
                ts = msg.timestamp
                ns = round(ts * 1e9) if ts and ts > 1e9 else time.time_ns()
                self._put(msg.arbitration_id, bytes(msg.data), ns, "rx", bool(msg.is_extended_id))
            return msg

        handle.send_frame = send_frame
        handle.recv = recv_frame

    def _put(self, fid: int, data: bytes, ns: int, direction: str, ext: bool) -> None:
        self.frames += 1  # the sequence: the order the vehicle's loop saw (replay reads it, hil/replay/source.py)
        self.queue.put(
            self.topic, can_frame(self.codec, fid, data, ns, direction, self.bus, ext), time.time_ns(), ns, self.frames
        )

    def input_recorder(self) -> Any:
        """An InputRecorder (hil.transport.input_record) whose records this tap numbers in the
        sequence of its frames (the vehicle loop's thread writes both), or None without a log."""
        if self.queue is None:
            return None
        from hil.transport.input_record import InputRecorder

        queue, topic = self.queue, self.input_topic

        def put(msg: Any) -> None:
            self.frames += 1
            ns = time.time_ns()
            queue.put(topic, msg, ns, ns, self.frames)

        return InputRecorder(put)

    def close(self) -> None:
        if self.queue is not None:
            self.queue.close()


# ---- world process: the truth -----------------------------------------------------------------


class TruthLink:
    """The world's bench-only publisher of snorkel/<id>/truth (a Zenoh peer that connects to the
    station side; it never connects to the vehicle)."""

    def __init__(self, vehicle_id: str, connect: str, wait_s: float = 0.0, security: Any = None) -> None:
        import zenoh

        from drivers.link.config import LinkConfig, open_session
        from drivers.link.telemetry import encoding_for

        # security: BenchSecrets.world(); the recorder's truth endpoint accepts the world user only
        self.session = open_session(LinkConfig("station", vehicle_id, connect=(connect,), security=security))
        kind = keys.kind("truth")
        # BLOCK, not Zenoh's default DROP (which drops a sample when the session's queue is still full
        # after 1 ms): a world on a loaded machine lost 31 of a lockstep run's 1600 truth samples. The
        # truth never leaves this machine's loopback, and the world waits rather than lose ground truth
        # (Zenoh closes the link after 5 s blocked, so a stalled recorder cannot hold the world for ever).
        self.pub = self.session.declare_publisher(
            keys.key(vehicle_id, "truth"), encoding=encoding_for(kind), congestion_control=zenoh.CongestionControl.BLOCK
        )
        self.published = 0
        if wait_s > 0:
            deadline = time.monotonic() + wait_s
            while not self.pub.matching_status.matching and time.monotonic() < deadline:
                time.sleep(0.01)
            if not self.pub.matching_status.matching:
                _say(
                    f"warning: no subscriber of snorkel/{vehicle_id}/truth within {wait_s:g} s; "
                    "the world starts anyway (the truth of the first steps may not be recorded)"
                )

    def __call__(self, sample: Any) -> None:
        self.pub.put(truth_message(sample, time.time_ns()).SerializeToString())
        self.published += 1

    def close(self) -> None:
        try:
            self.pub.undeclare()
        finally:
            self.session.close()
