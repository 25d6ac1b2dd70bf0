"""`snorkel-hil review`: turn an MCAP run log into a Rerun recording with a blueprint.

The log is read with :mod:`drivers.logread`; channels are found by their
protobuf schema (``snorkel.Control``, ``snorkel.TruthState``, ...), so the
vehicle id in the topic (``snorkel/<id>/<kind>``, :mod:`drivers.link.keys`)
does not matter.  Everything goes on two timelines:

- ``sim_time`` (duration): the run's simulated time, ``sim_time_s`` of the
  message; messages without one (station events, commands, link state) get
  theirs by interpolating their log time on the control channel's
  (log time, sim time) pairs;
- ``log_time`` (timestamp): when the recorder received the message.

Entities (all scalars are sent with ``send_columns``, one call per series):

==============================  ==============================================
``/dof/<dof>/reference``        DofControl.reference_position
``/dof/<dof>/measured``         DofControl.measured_position
``/dof/<dof>/true``             truth: surge distance, depth_m, yaw_unwrapped_rad
``/dof/<dof>/error``            DofControl.position_error
``/thrust/<name>/setpoint``     Thruster.thrust_setpoint_N (``applied`` too)
``/thrust/limit/max|min``       +-thrust_max_N (metadata ``run.thrust_max_N``,
                                else ``configs/thrusters.toml``)
``/afsm/<dof>/<estimate>``      f_hat, g_hat, theta_f_norm, theta_g_norm
``/nodes/<what>/<node>``        heartbeat_age_s, bad_frames, state (0 ok .. 3 fault)
``/bus/...``                    bus_load_percent, frames_per_s, bad frames
``/link/...``                   telemetry gap, mode code, LinkState fields
``/events/...``                 TextLog: events, mode changes, commands
``/tank``                       3D: tank cylinder, vehicle box moved by truth
==============================  ==============================================

Only the control channel is required; every other missing channel is
reported in :attr:`ReviewResult.notes` and its views stay empty.
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from hil.errors import LogError
from station.viewer_privacy import viewer_environment

__all__ = [
    "ReviewData",
    "ReviewResult",
    "load_review_data",
    "build_blueprint",
    "send_recording",
    "review",
    "has_display",
    "write_synthetic_log",
    "SyntheticRun",
    "review_seconds_for_10min",
    "SCHEMAS",
]

DOFS = ("surge", "heave", "yaw")
THRUSTER_NAMES = ("port", "stbd", "vfwd", "vaft")
TANK_RADIUS_M = 0.9      # 1.8 m diameter (docs/paper-readings.md)
TANK_DEPTH_M = 2.0
VEHICLE_SIZE_M = (0.7, 0.5, 0.5)  # configs/vehicle.toml rigid_body length x beam x height
NODE_STATES = {"ok": 0.0, "stale": 1.0, "lost": 2.0, "fault": 3.0}
MODE_CODES = {"disarmed": 0.0, "armed": 1.0, "failsafe": 2.0}
LEVELS = {"debug": "DEBUG", "info": "INFO", "warning": "WARN", "warn": "WARN", "error": "ERROR",
          "critical": "CRITICAL"}

#: link kind -> protobuf full name of its payload (drivers.link.keys.KINDS)
SCHEMAS = {
    "control": "snorkel.Control",
    "truth": "snorkel.TruthState",
    "thrusters": "snorkel.Thrusters",
    "nodes": "snorkel.NodeHealth",
    "bus": "snorkel.BusStats",
    "mode": "snorkel.Mode",
    "events": "snorkel.Event",
    "link": "snorkel.LinkState",
    "cmd": "snorkel.Command",
    "reply": "snorkel.CommandReply",
}
REQUIRED = ("control",)
_COLORS = {
    "reference": (230, 159, 0), "measured": (0, 114, 178), "true": (0, 158, 115), "error": (213, 94, 0),
    "setpoint": (0, 114, 178), "applied": (0, 158, 115), "limit": (200, 0, 0),
    "f_hat": (0, 114, 178), "g_hat": (213, 94, 0), "theta_f_norm": (0, 158, 115), "theta_g_norm": (204, 121, 167),
}


# ---- reading -------------------------------------------------------------------------------


@dataclass
class _Series:
    sim: list[float] = field(default_factory=list)   # NaN = unknown, filled from log time
    log: list[int] = field(default_factory=list)
    val: list[float] = field(default_factory=list)

    def add(self, sim: float, log: int, v: float) -> None:
        self.sim.append(sim)
        self.log.append(log)
        self.val.append(v)


@dataclass
class _Texts:
    sim: list[float] = field(default_factory=list)
    log: list[int] = field(default_factory=list)
    text: list[str] = field(default_factory=list)
    level: list[str] = field(default_factory=list)

    def add(self, sim: float, log: int, text: str, level: str) -> None:
        self.sim.append(sim)
        self.log.append(log)
        self.text.append(text)
        self.level.append(level)


@dataclass
class ReviewData:
    """What the recording is built from (plain arrays and lists)."""

    path: str
    topics: dict[str, str]                       # kind -> topic used
    counts: dict[str, int]                       # kind -> messages read
    metadata: dict[str, dict[str, str]]
    channels: list[tuple[str, str, int]]         # (topic, schema, count) of the whole log
    series: dict[str, _Series]                   # entity path -> scalar series
    texts: dict[str, _Texts]                     # entity path -> text log
    pose: dict[str, np.ndarray]                  # sim, log, x, y, depth, heading (truth)
    thrust_max_N: float
    thrust_max_source: str
    thrusters: list[str]
    nodes: list[str]
    control_sim: np.ndarray
    control_log: np.ndarray
    notes: list[str]


def _find_topics(channels: Iterable[Any]) -> tuple[dict[str, str], list[str]]:
    """kind -> topic, by schema; when a schema is on several topics prefer `.../<kind>`."""
    by_schema: dict[str, list[str]] = {}
    for c in channels:
        by_schema.setdefault(c.schema_name, []).append(c.topic)
    topics: dict[str, str] = {}
    notes: list[str] = []
    for kind, schema in SCHEMAS.items():
        cands = by_schema.get(schema, [])
        if not cands:
            continue
        pick = next((t for t in cands if t.rsplit("/", 1)[-1] == kind), cands[0])
        if len(cands) > 1:
            notes.append(f"{schema} is on {len(cands)} topics ({', '.join(cands)}); using {pick}")
        topics[kind] = pick
    return topics, notes


def _missing_error(path: Any, kind: str, channels: Iterable[Any]) -> LogError:
    present = ", ".join(f"{c.topic} [{c.schema_name}]" for c in channels) or "none"
    return LogError(
        f"{path}: cannot review: no {SCHEMAS[kind]} channel (key snorkel/<vehicle-id>/{kind}, "
        f"per-DOF controller telemetry) or it holds no messages; channels present: {present}"
    )


def _thrust_limit(metadata: Mapping[str, Mapping[str, str]]) -> tuple[float, str]:
    v = metadata.get("run", {}).get("thrust_max_N")
    if v is not None:
        try:
            return float(v), "metadata run.thrust_max_N"
        except ValueError:
            raise LogError(f"metadata run.thrust_max_N: expected a number, got {v!r}") from None
    from hil.config import load_thrusters

    return float(load_thrusters().thrust_max_N), "configs/thrusters.toml"


def _surge_distance(truth_sim: np.ndarray, u: np.ndarray, given: np.ndarray | None) -> np.ndarray:
    """Surge distance travelled (m): TruthState.surge_distance_m when the schema has it,
    else the trapezoid integral of u_m_s over sim time (same rule as station.log_metrics)."""
    if given is not None:
        return given
    if len(u) == 0:
        return u
    dt = np.diff(truth_sim)
    return np.concatenate([[0.0], np.cumsum(0.5 * (u[1:] + u[:-1]) * dt)])


def load_review_data(path: str | os.PathLike[str]) -> ReviewData:
    """Read the channels review needs in one pass; LogError if the control channel is missing."""
    from drivers import logread

    inf = logread.info(path)
    chans = inf.channels
    topics, notes = _find_topics(chans)
    counts_in_log = {c.topic: c.message_count for c in chans}
    for kind in REQUIRED:
        if kind not in topics or counts_in_log.get(topics[kind], 0) == 0 and inf.complete:
            raise _missing_error(path, kind, chans)
    for kind in ("truth", "thrusters", "nodes", "bus", "mode", "events"):
        if kind not in topics:
            notes.append(f"no {SCHEMAS[kind]} channel (snorkel/<id>/{kind}): its views are empty")
    kind_of = {t: k for k, t in topics.items()}
    thrust_max, thrust_src = _thrust_limit(inf.metadata)

    S: dict[str, _Series] = {}
    T: dict[str, _Texts] = {}

    def ser(p: str) -> _Series:
        s = S.get(p)
        if s is None:
            s = S[p] = _Series()
        return s

    def txt(p: str) -> _Texts:
        s = T.get(p)
        if s is None:
            s = T[p] = _Texts()
        return s

    nan = math.nan
    counts = {k: 0 for k in topics}
    c_sim: list[float] = []
    c_log: list[int] = []
    tr: dict[str, list[float]] = {k: [] for k in ("sim", "log", "x", "y", "depth", "heading", "yaw", "u", "sd")}
    has_sd = None
    thr_names: list[str] = []
    node_names: list[str] = []
    last_mode: tuple[str, str, str] | None = None
    last_bus: tuple[float, float] | None = None
    damaged = not inf.complete
    if damaged:
        notes.append("log is damaged (no footer): showing its readable part; run `snorkel-hil log recover`")

    for m in logread.iter_messages(path, list(topics.values()), damaged_ok=True):
        kind = kind_of[m.topic]
        counts[kind] += 1
        msg = m.message
        lt = m.log_time_ns
        if kind == "control":
            t = msg.sim_time_s
            c_sim.append(t)
            c_log.append(lt)
            for d in msg.dofs:
                base = f"/dof/{d.dof}"
                ser(base + "/reference").add(t, lt, d.reference_position)
                ser(base + "/measured").add(t, lt, d.measured_position)
                ser(base + "/error").add(t, lt, d.position_error)
                a = f"/afsm/{d.dof}"
                ser(a + "/f_hat").add(t, lt, d.f_hat)
                ser(a + "/g_hat").add(t, lt, d.g_hat)
                ser(a + "/theta_f_norm").add(t, lt, d.theta_f_norm)
                ser(a + "/theta_g_norm").add(t, lt, d.theta_g_norm)
        elif kind == "truth":
            if has_sd is None:
                has_sd = "surge_distance_m" in msg.DESCRIPTOR.fields_by_name
            tr["sim"].append(msg.sim_time_s)
            tr["log"].append(lt)
            tr["x"].append(msg.x_m)
            tr["y"].append(msg.y_m)
            tr["depth"].append(msg.depth_m)
            tr["heading"].append(msg.heading_rad)
            tr["yaw"].append(msg.yaw_unwrapped_rad)
            tr["u"].append(msg.u_m_s)
            if has_sd:
                tr["sd"].append(msg.surge_distance_m)
        elif kind == "thrusters":
            t = msg.sim_time_s
            for i, th in enumerate(msg.thrusters):
                name = th.name or (THRUSTER_NAMES[i] if i < len(THRUSTER_NAMES) else f"t{i}")
                if name not in thr_names:
                    thr_names.append(name)
                ser(f"/thrust/{name}/setpoint").add(t, lt, th.thrust_setpoint_N)
                ser(f"/thrust/{name}/applied").add(t, lt, th.thrust_applied_N)
        elif kind == "nodes":
            t = msg.sim_time_s
            for nd in msg.nodes:
                if nd.name not in node_names:
                    node_names.append(nd.name)
                ser(f"/nodes/heartbeat_age_s/{nd.name}").add(t, lt, nd.heartbeat_age_s)
                ser(f"/nodes/bad_frames/{nd.name}").add(t, lt, float(nd.bad_frames))
                ser(f"/nodes/state/{nd.name}").add(t, lt, NODE_STATES.get(nd.state, 4.0))
        elif kind == "bus":
            t = msg.sim_time_s
            ser("/bus/load_percent").add(t, lt, msg.bus_load_percent)
            total = float(msg.frames_rx + msg.frames_tx)
            if last_bus is not None and lt > last_bus[0]:
                ser("/bus/frames_per_s").add(t, lt, (total - last_bus[1]) / ((lt - last_bus[0]) / 1e9))
            last_bus = (lt, total)
            for k, v in msg.bad_frames_by_kind.items():
                ser(f"/bus/bad_frames/{k}").add(t, lt, float(v))
        elif kind == "mode":
            t = msg.sim_time_s
            ser("/link/mode").add(t, lt, MODE_CODES.get(msg.mode, 3.0))
            key = (msg.mode, msg.reason, msg.scenario)
            if key != last_mode:
                last_mode = key
                lvl = "WARN" if msg.mode == "failsafe" else "INFO"
                extra = f" ({msg.reason})" if msg.reason else ""
                scen = f", scenario {msg.scenario}" if msg.scenario else ""
                txt("/events/mode").add(t, lt, f"mode {msg.mode}{extra}{scen}", lvl)
        elif kind == "events":
            t = msg.sim_time_s if msg.sim_time_s > 0 else nan
            src = f"[{msg.source}] " if msg.source else ""
            txt("/events/log").add(t, lt, src + msg.text, LEVELS.get(msg.severity.lower(), "INFO"))
        elif kind == "link":
            ser("/link/up").add(nan, lt, 1.0 if msg.up else 0.0)
            ser("/link/rtt_ms").add(nan, lt, msg.rtt_ms)
            ser("/link/loss_fraction").add(nan, lt, msg.loss_fraction)
            ser("/link/since_last_telemetry_s").add(nan, lt, msg.since_last_telemetry_s)
        elif kind == "cmd":
            which = msg.WhichOneof("kind") or "?"
            body = getattr(msg, which) if which != "?" else None
            detail = str(body).replace("\n", " ").strip() if body is not None else ""
            txt("/events/commands").add(nan, lt, f"command {msg.id}: {which} {detail}".strip(), "INFO")
        elif kind == "reply":
            state = "applied" if msg.applied else "REJECTED"
            txt("/events/commands").add(nan, lt, f"reply {msg.id}: {state} {msg.reason}".strip(),
                                        "INFO" if msg.applied else "WARN")

    if counts.get("control", 0) == 0:
        raise _missing_error(path, "control", chans)
    control_sim = np.asarray(c_sim, dtype=float)
    control_log = np.asarray(c_log, dtype=np.int64)
    if len(control_log) > 1:
        gap = np.diff(control_log) / 1e9
        s = ser("/link/telemetry_gap_s")
        s.sim, s.log, s.val = list(control_sim[1:]), list(control_log[1:]), list(gap)

    pose: dict[str, np.ndarray] = {}
    if tr["sim"]:
        pose = {k: np.asarray(v) for k, v in tr.items() if k != "sd"}
        sd = _surge_distance(pose["sim"], pose["u"], np.asarray(tr["sd"]) if has_sd else None)
        if not has_sd:
            notes.append("TruthState has no surge_distance_m: true surge distance = integral of u_m_s")
        for dof, v in (("surge", sd), ("heave", pose["depth"]), ("yaw", pose["yaw"])):
            s = ser(f"/dof/{dof}/true")
            s.sim, s.log, s.val = list(pose["sim"]), list(pose["log"]), list(v)
    return ReviewData(
        str(path), topics, counts, inf.metadata, [(c.topic, c.schema_name, c.message_count) for c in chans],
        S, T, pose, thrust_max, thrust_src, thr_names, node_names, control_sim, control_log, notes,
    )


# ---- the recording ---------------------------------------------------------------------------


def build_blueprint(data: ReviewData) -> Any:
    import rerun.blueprint as rrb

    def ts(origin: str, name: str, contents: Any = "$origin/**") -> Any:
        return rrb.TimeSeriesView(origin=origin, contents=contents, name=name)

    dof_views = [ts(f"/dof/{d}", f"{d}: reference, measured, true, error") for d in DOFS]
    thr = data.thrusters or list(THRUSTER_NAMES)
    thrust_views = [ts(f"/thrust/{n}", f"thrust {n} (N)", [f"/thrust/{n}/**", "/thrust/limit/**"]) for n in thr]
    afsm_views = [ts(f"/afsm/{d}", f"AFSM {d}: f_hat, g_hat, |theta|") for d in DOFS]
    can_views = [
        ts("/nodes/heartbeat_age_s", "node heartbeat age (s)"),
        ts("/nodes/state", "node state (0 ok, 1 stale, 2 lost, 3 fault)"),
        ts("/nodes/bad_frames", "node bad frames"),
        ts("/bus", "bus load (%), frames/s, bad frames"),
    ]
    link_views = [
        ts("/link", "link: telemetry gap (s), mode (0 disarmed, 1 armed, 2 failsafe), link state"),
    ]
    left = rrb.Tabs(
        rrb.Vertical(*dof_views, name="DOFs"),
        rrb.Grid(*thrust_views, name="Thrust"),
        rrb.Vertical(*afsm_views, name="AFSM"),
        rrb.Grid(*can_views, name="CAN nodes & bus"),
        rrb.Vertical(*link_views, name="Link & mode"),
        active_tab=0,
    )
    right = rrb.Vertical(
        rrb.Spatial3DView(origin="/tank", name="vehicle in the tank"),
        rrb.TextLogView(origin="/events", name="events"),
        rrb.TextDocumentView(origin="/run", name="run"),
        row_shares=[3, 2, 1],
    )
    return rrb.Blueprint(rrb.Horizontal(left, right, column_shares=[3, 2]),
                         rrb.TimePanel(timeline="sim_time"), collapse_panels=False)


def _fill_sim(sim: Iterable[float], log: Iterable[int], data: ReviewData) -> np.ndarray:
    s = np.asarray(list(sim) if not isinstance(sim, np.ndarray) else sim, dtype=float)
    bad = np.isnan(s)
    if bad.any():
        lg = np.asarray(list(log), dtype=np.int64)
        if len(data.control_log) >= 2:
            s[bad] = np.interp(lg[bad].astype(float), data.control_log.astype(float), data.control_sim)
        else:
            s[bad] = (lg[bad] - lg.min()) / 1e9
    return s


def _indexes(sim: np.ndarray, log: Iterable[int]) -> list[Any]:
    import rerun as rr

    return [
        rr.TimeColumn("sim_time", duration=sim),
        rr.TimeColumn("log_time", timestamp=np.asarray(list(log) if not isinstance(log, np.ndarray) else log,
                                                       dtype=np.int64).astype("datetime64[ns]")),
    ]


def _markdown(data: ReviewData) -> str:
    lines = [f"# {Path(data.path).name}", "", "| topic | schema | messages |", "| --- | --- | --- |"]
    lines += [f"| `{t}` | `{s}` | {n} |" for t, s, n in data.channels]
    for name, kv in data.metadata.items():
        lines += ["", f"## metadata `{name}`", ""]
        lines += [f"- **{k}**: {v}" for k, v in kv.items()]
    lines += ["", f"thrust limit {data.thrust_max_N:g} N ({data.thrust_max_source})"]
    if data.notes:
        lines += ["", "## notes", ""] + [f"- {n}" for n in data.notes]
    return "\n".join(lines)


def send_recording(rec: Any, data: ReviewData) -> None:
    """Send everything in ``data`` to the recording stream ``rec``."""
    import rerun as rr

    for p, s in data.series.items():
        if not s.val:
            continue
        sim = _fill_sim(s.sim, s.log, data)
        rec.send_columns(p, indexes=_indexes(sim, s.log), columns=rr.Scalars.columns(scalars=np.asarray(s.val, float)))
        leaf = p.rsplit("/", 1)[-1]
        color = _COLORS.get(leaf)
        rec.log(p, rr.SeriesLines(names=leaf, colors=color) if color else rr.SeriesLines(names=leaf), static=True)
    # saturation limits: constant lines over the run
    t0, t1 = float(data.control_sim.min()), float(data.control_sim.max())
    l0, l1 = int(data.control_log.min()), int(data.control_log.max())
    for name, v in (("max", data.thrust_max_N), ("min", -data.thrust_max_N)):
        p = f"/thrust/limit/{name}"
        rec.send_columns(p, indexes=_indexes(np.array([t0, t1]), [l0, l1]), columns=rr.Scalars.columns(scalars=[v, v]))
        rec.log(p, rr.SeriesLines(names=f"limit {v:+.2f} N", colors=_COLORS["limit"], widths=1.0), static=True)
    for p, tx in data.texts.items():
        if not tx.text:
            continue
        sim = _fill_sim(tx.sim, tx.log, data)
        order = np.argsort(sim, kind="stable")
        rec.send_columns(
            p, indexes=_indexes(sim[order], np.asarray(tx.log, dtype=np.int64)[order]),
            columns=rr.TextLog.columns(text=[tx.text[i] for i in order], level=[tx.level[i] for i in order]),
        )
    # 3D: the tank (centre of the floor circle at x = y = 0, depth 0 = surface, z down) and the vehicle
    rec.log("/tank", rr.ViewCoordinates.RIGHT_HAND_Z_DOWN, static=True)
    rec.log("/tank/walls", rr.Cylinders3D(lengths=[TANK_DEPTH_M], radii=[TANK_RADIUS_M],
                                          centers=[[0.0, 0.0, TANK_DEPTH_M / 2]], colors=[(80, 140, 200, 60)],
                                          fill_mode="MajorWireframe", labels=["tank 1.8 m x 2 m"]), static=True)
    rec.log("/tank/surface", rr.Boxes3D(half_sizes=[[TANK_RADIUS_M, TANK_RADIUS_M, 0.001]],
                                        colors=[(120, 180, 255, 40)]), static=True)
    half = [v / 2 for v in VEHICLE_SIZE_M]
    rec.log("/tank/vehicle/body", rr.Boxes3D(half_sizes=[half], colors=[(250, 200, 40)], labels=["snorkel"],
                                             fill_mode="Solid"), static=True)
    rec.log("/tank/vehicle/forward", rr.Arrows3D(origins=[[0.0, 0.0, 0.0]], vectors=[[0.6, 0.0, 0.0]],
                                                 colors=[(220, 60, 60)]), static=True)
    if data.pose:
        P = data.pose
        sim = np.asarray(P["sim"], float)
        h = np.asarray(P["heading"], float)
        quat = np.stack([np.zeros_like(h), np.zeros_like(h), np.sin(h / 2), np.cos(h / 2)], axis=1)  # xyzw, about z
        rec.send_columns(
            "/tank/vehicle", indexes=_indexes(sim, P["log"]),
            columns=rr.Transform3D.columns(translation=np.stack([P["x"], P["y"], P["depth"]], axis=1),
                                           quaternion=quat),
        )
        pts = np.stack([P["x"], P["y"], P["depth"]], axis=1)
        step = max(1, len(pts) // 4000)
        rec.log("/tank/path", rr.LineStrips3D([pts[::step]], colors=[(150, 150, 150)], radii=[0.005]), static=True)
    rec.log("/run/metadata", rr.TextDocument(_markdown(data), media_type=rr.MediaType.MARKDOWN), static=True)


def has_display(env: Mapping[str, str] | None = None) -> bool:
    env = os.environ if env is None else env
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


@dataclass
class ReviewResult:
    log: str
    rrd: str | None          # the .rrd written, None if only spawned
    spawned: bool
    seconds: float           # read + build + write time
    counts: dict[str, int]
    notes: list[str]


def review(
    log: str | os.PathLike[str],
    rrd: str | os.PathLike[str] | None = None,
    *,
    spawn: bool | None = None,
    env: Mapping[str, str] | None = None,
    analytics: bool = False,
) -> ReviewResult:
    """Build the Rerun recording of ``log``.

    ``spawn=None``: spawn the viewer when there is a display ($DISPLAY or
    $WAYLAND_DISPLAY).  Without spawning, the recording goes to ``rrd``
    (default ``LOG.rrd`` next to the log); with spawning, to the viewer and,
    if ``rrd`` is given, also to that file.  The viewer sends Rerun no usage analytics unless
    ``analytics`` (opt in; station/viewer_privacy.py).
    """
    import rerun as rr

    t_start = time.perf_counter()
    log = Path(log)
    do_spawn = has_display(env) if spawn is None else bool(spawn)
    out: Path | None = Path(rrd) if rrd is not None else (None if do_spawn else log.with_suffix(".rrd"))
    if out is not None and out.resolve() == log.resolve():
        raise LogError(f"{out}: the .rrd would overwrite the log; choose another --rrd path")
    data = load_review_data(log)
    bp = build_blueprint(data)
    rec = rr.RecordingStream("snorkel-hil-review", recording_id=f"review-{log.stem}", send_properties=False)
    if out is not None:
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            with open(out, "wb"):
                pass
        except OSError as err:
            raise LogError(f"{out}: cannot write the recording: {err.strerror}") from err
    if do_spawn and out is not None:
        with viewer_environment(analytics):
            rec.spawn(connect=False)
        rec.set_sinks(rr.GrpcSink(), rr.FileSink(str(out)), default_blueprint=bp)
    elif do_spawn:
        with viewer_environment(analytics):
            rec.spawn(default_blueprint=bp)
    else:
        assert out is not None
        rec.save(str(out), default_blueprint=bp)
    rec.send_recording_name(log.stem)
    send_recording(rec, data)
    rec.flush()
    rec.disconnect()
    return ReviewResult(str(log), str(out) if out is not None else None, do_spawn, time.perf_counter() - t_start,
                        data.counts, data.notes)


# ---- synthetic run log (tests and `perf --suite log`) ---------------------------------------------


@dataclass
class SyntheticRun:
    """A synthetic run and the arrays that were written into its log."""

    path: str
    vehicle_id: str
    t: np.ndarray                          # control instants (sim s)
    x_d: dict[str, np.ndarray]             # reference position per DOF
    v_d: dict[str, np.ndarray]
    true_pos: dict[str, np.ndarray]        # surge distance / depth / unwrapped yaw (truth)
    true_vel: dict[str, np.ndarray]        # u / w / r (truth)
    setpoints: np.ndarray                  # (n, 4) limited setpoints, port stbd vfwd vaft
    thrust_max_N: float
    window_s: float
    position_kind: dict[str, str]
    metadata: dict[str, dict[str, str]]
    counts: dict[str, int]


def write_synthetic_log(
    path: str | os.PathLike[str],
    duration_s: float = 20.0,
    *,
    vehicle_id: str = "synth-1",
    period_s: float = 0.1,
    nodes_hz: float = 2.0,
    can_per_s: float = 200.0,
    omit: Iterable[str] = (),
    seed: int = 1,
    thrust_max_N: float | None = None,
    run_metadata: Mapping[str, str] | None = None,
    t0_ns: int = 1_765_000_000_000_000_000,
) -> SyntheticRun:
    """Write a realistic-looking run log with :class:`drivers.recorder.Recorder`.

    Topics are the link keys ``snorkel/<vehicle_id>/<kind>`` with their real
    messages: control, thrusters, nodes, bus, mode, events, truth (every
    control instant) and can (``can_per_s`` frames per second).  ``omit`` drops
    kinds (e.g. ``("truth",)``) to make incomplete logs.  The dynamics are made
    up (first-order tracking of square / triangle / sine references), the
    thrust limits and the allocation are the real ones.
    """
    from drivers import proto
    from drivers.link.keys import key
    from drivers.recorder import Recorder
    from hil.config import load_thrusters

    omit = set(omit)
    rng = np.random.default_rng(seed)
    cfg = load_thrusters()
    tmax = float(cfg.thrust_max_N if thrust_max_N is None else thrust_max_N)
    arm = cfg.model.lever_arm_m
    n = int(round(duration_s / period_s))
    t = np.arange(n) * period_s
    window = 5.0 if duration_s > 10 else duration_s / 4
    kind = {"surge": "velocity", "heave": "position", "yaw": "position"}
    # references
    yaw_d = np.radians(30.0) * np.sign(np.sin(2 * np.pi * t / 20.0) + 1e-12)
    heave_d = 0.8 + 0.3 * (2 / np.pi) * np.arcsin(np.sin(2 * np.pi * t / 30.0))
    u_d = 0.15 * np.sin(2 * np.pi * t / 40.0)
    surge_d = np.concatenate([[0.0], np.cumsum(u_d[:-1] * period_s)])
    x_d = {"surge": surge_d, "heave": heave_d, "yaw": yaw_d}
    v_d = {"surge": u_d, "heave": np.gradient(heave_d, period_s), "yaw": np.gradient(yaw_d, period_s)}
    # truth: first-order tracking with noise; position integrated from velocity
    lag = {"surge": 1.5, "heave": 2.0, "yaw": 1.2}
    pos = {d: np.zeros(n) for d in DOFS}
    vel = {d: np.zeros(n) for d in DOFS}
    pos["heave"][0] = 0.5
    for k in range(1, n):
        for d in DOFS:
            if d == "surge":
                v = vel[d][k - 1] + period_s / lag[d] * (u_d[k - 1] - vel[d][k - 1])
            else:
                v = (x_d[d][k - 1] - pos[d][k - 1]) / lag[d]
            v += rng.normal(0, 0.003)
            vel[d][k] = v
            pos[d][k] = pos[d][k - 1] + 0.5 * (vel[d][k - 1] + v) * period_s
    # surge distance (TruthState.surge_distance_m): the trapezoid of u, as the plant integrates it here
    surge_dist = pos["surge"]
    heading = (pos["yaw"] + np.pi) % (2 * np.pi) - np.pi
    xs = np.zeros(n)
    ys = np.zeros(n)
    for k in range(1, n):
        ds = surge_dist[k] - surge_dist[k - 1]
        xs[k] = np.clip(xs[k - 1] + ds * math.cos(heading[k - 1]), -0.6, 0.6)
        ys[k] = np.clip(ys[k - 1] + ds * math.sin(heading[k - 1]), -0.6, 0.6)
    # control effort -> allocation -> limits
    gains = {"surge": 60.0, "heave": 80.0, "yaw": 25.0}
    tau = {d: gains[d] * (x_d[d] - pos[d]) + 10.0 * (v_d[d] - vel[d]) for d in DOFS}
    tau["surge"] = gains["surge"] * (u_d - vel["surge"])
    demand = np.stack([0.5 * tau["surge"] + tau["yaw"] / (2 * arm), 0.5 * tau["surge"] - tau["yaw"] / (2 * arm),
                       0.5 * tau["heave"], 0.5 * tau["heave"]], axis=1)
    sp = np.clip(demand, -tmax, tmax)
    sat = np.abs(sp) >= tmax - 1e-6
    applied_tau = {"surge": sp[:, 0] + sp[:, 1], "heave": sp[:, 2] + sp[:, 3], "yaw": arm * (sp[:, 0] - sp[:, 1])}

    md_run = {
        "scenario": "synthetic-yaw-square", "controller": "afsm", "controllers": "surge=pi,heave=pi,yaw=afsm",
        "transport": "lockstep", "seed": str(seed), "plant": "tank", "control_period_s": repr(period_s),
        "adaptation_window_s": repr(window), "thrust_max_N": repr(tmax), "sim_s": repr(n * period_s),
        "wall_s": repr(round(n * period_s / 8.0, 3)),
        **{f"position_kind_{d}": kind[d] for d in DOFS},
    }
    md_run.update(run_metadata or {})
    metadata = {"run": md_run, "versions": {"snorkel-hil": "synthetic", "python": "3"}}
    ctl = dict(p.split("=") for p in md_run["controllers"].split(",")) if "controllers" in md_run else {}
    topic = {k: key(vehicle_id, k) for k in ("control", "thrusters", "nodes", "bus", "mode", "events", "truth", "can")}
    counts = {k: 0 for k in topic}
    nodes = ("gyro", "hmr3000", "pressure", "dvl", *(f"thruster_{m}" for m in THRUSTER_NAMES))
    node_every = max(1, int(round(1.0 / (nodes_hz * period_s))))
    bus_every = max(1, int(round(1.0 / period_s)))
    can_per_step = can_per_s * period_s
    can_acc = 0.0
    frames_rx = frames_tx = 0
    can_names = [("THR_SETPOINT_" + m.upper(), 0x100 + i, "tx") for i, m in enumerate(THRUSTER_NAMES)] + \
                [("THR_STATUS_" + m.upper(), 0x180 + i, "rx") for i, m in enumerate(THRUSTER_NAMES)] + \
                [("GYRO_RATES", 0x200, "rx"), ("HMR3000_ATTITUDE", 0x210, "rx"), ("PRESSURE_DEPTH", 0x220, "rx"),
                 ("DVL_VELOCITY", 0x230, "rx")]
    cf = proto.CanFrame()
    with Recorder(path, metadata) as rec:
        def put(k: str, msg: Any, lt: int) -> None:
            if k in omit:
                return
            rec.write(topic[k], msg, lt, lt)
            counts[k] += 1

        def event(text: str, sev: str, src: str, sim: float, lt: int) -> None:
            put("events", proto.Event(stamp_ns=lt, sim_time_s=sim, source=src, severity=sev, text=text), lt)

        event("run started: synthetic-yaw-square", "info", "station", 0.0, t0_ns - 1_000_000)
        put("mode", proto.Mode(stamp_ns=t0_ns, sim_time_s=0.0, mode="armed", reason="headless",
                               scenario="synthetic-yaw-square"), t0_ns)
        for k in range(n):
            tk = float(t[k])
            lt = t0_ns + int(round(tk * 1e9 / 8.0))  # lockstep: 8x faster than real time
            put("truth", proto.TruthState(
                stamp_ns=lt, sim_time_s=tk, x_m=xs[k], y_m=ys[k], depth_m=pos["heave"][k], heading_rad=heading[k],
                yaw_unwrapped_rad=pos["yaw"][k], u_m_s=vel["surge"][k], v_m_s=0.0, w_m_s=vel["heave"][k],
                r_rad_s=vel["yaw"][k], prop_speed_rad_s=list(np.sign(sp[k]) * np.sqrt(np.abs(sp[k]) / tmax) * 314.0),
                thrust_N=list(sp[k]), thruster_names=list(THRUSTER_NAMES), surge_distance_m=surge_dist[k],
                contact={"surface": False, "bottom": False, "wall": bool(abs(xs[k]) >= 0.6 or abs(ys[k]) >= 0.6)},
            ), lt)
            c = proto.Control(stamp_ns=lt + 200_000, sim_time_s=tk, step=k)
            for d in DOFS:
                c.dofs.add(
                    dof=d, controller=ctl.get(d, "pi"), reference_position=x_d[d][k], reference_velocity=v_d[d][k],
                    measured_position=pos[d][k] + rng.normal(0, 0.002), measured_velocity=vel[d][k] + rng.normal(0, 0.002),
                    position_error=x_d[d][k] - pos[d][k], velocity_error=v_d[d][k] - vel[d][k],
                    sliding_surface=(v_d[d][k] - vel[d][k]) + 0.5 * (x_d[d][k] - pos[d][k]), tau_demand=tau[d][k],
                    tau_applied=applied_tau[d][k], saturated=bool(sat[k, 0] | sat[k, 1]) if d != "heave" else bool(sat[k, 2]),
                    f_hat=0.1 * math.sin(0.05 * tk) if ctl.get(d) == "afsm" else 0.0,
                    g_hat=1.0 + 0.05 * math.cos(0.03 * tk) if ctl.get(d) == "afsm" else 0.0,
                    theta_f_norm=0.5 * (1 - math.exp(-tk / 30)) if ctl.get(d) == "afsm" else 0.0,
                    theta_g_norm=0.2 * (1 - math.exp(-tk / 60)) if ctl.get(d) == "afsm" else 0.0,
                )
            put("control", c, lt + 300_000)
            th = proto.Thrusters(stamp_ns=lt + 200_000, sim_time_s=tk)
            for i, m in enumerate(THRUSTER_NAMES):
                th.thrusters.add(name=m, thrust_setpoint_N=sp[k, i], thrust_applied_N=sp[k, i] * 0.9,
                                 prop_speed_rad_s=314.0 * math.sqrt(abs(sp[k, i]) / tmax),
                                 current_A=abs(sp[k, i]) / 0.27 / 48.0, saturated=bool(sat[k, i]))
            put("thrusters", th, lt + 350_000)
            if k % node_every == 0:
                nh = proto.NodeHealth(stamp_ns=lt, sim_time_s=tk)
                for j, name in enumerate(nodes):
                    stale = name == "dvl" and 0.4 < (tk / max(duration_s, 1e-9)) < 0.45
                    nh.nodes.add(name=name, node_id=j + 1, state="stale" if stale else "ok",
                                 heartbeat_age_s=0.6 if stale else 0.05 + 0.01 * (j % 3), bad_frames=k // 500)
                put("nodes", nh, lt + 400_000)
            if k % bus_every == 0:
                put("bus", proto.BusStats(stamp_ns=lt, sim_time_s=tk, frames_rx=frames_rx, frames_tx=frames_tx,
                                          bad_frames_by_kind={"crc": k // 1000, "short": 0},
                                          bus_load_percent=18.0 + rng.normal(0, 0.5), transport="vcan"), lt + 450_000)
                put("mode", proto.Mode(stamp_ns=lt, sim_time_s=tk, mode="armed", reason="headless",
                                       scenario="synthetic-yaw-square", scenario_progress=k / n), lt + 460_000)
            if k == n // 2:
                event("dvl heartbeat late", "warning", "dvl", tk, lt + 500_000)
            if sat[k].any() and (k == 0 or not sat[k - 1].any()):
                event(f"thrust saturated ({', '.join(m for m, s in zip(THRUSTER_NAMES, sat[k]) if s)})", "debug",
                      "vehicle", tk, lt + 500_000)
            if "can" not in omit:
                can_acc += can_per_step
                nf = int(can_acc)
                can_acc -= nf
                for j in range(nf):
                    name, fid, direction = can_names[j % len(can_names)]
                    flt = lt + j * int(period_s * 1e9 / 8.0 / max(nf, 1))
                    val = float(sp[k, j % 4]) if j % len(can_names) < 8 else float(pos["yaw"][k])
                    cf.Clear()
                    cf.stamp_ns = flt
                    cf.arbitration_id = fid
                    cf.data = np.float32(val).tobytes() + (k & 0xFFFF).to_bytes(2, "little") + b"\x00\x00"
                    cf.direction = direction
                    cf.bus = "vcan0"
                    cf.message_name = name
                    cf.decoded["value"] = val
                    cf.decoded["step"] = float(k & 0xFFFF)
                    put("can", cf, flt)
                    if direction == "tx":
                        frames_tx += 1
                    else:
                        frames_rx += 1
        tend = t0_ns + int(round(n * period_s * 1e9 / 8.0))
        put("mode", proto.Mode(stamp_ns=tend, sim_time_s=n * period_s, mode="disarmed", reason="scenario finished",
                               scenario="synthetic-yaw-square", scenario_progress=1.0), tend)
        event("run finished", "info", "station", 0.0, tend + 1_000_000)
    return SyntheticRun(
        str(path), vehicle_id, t, x_d, v_d, {d: pos[d].copy() for d in DOFS}, {d: vel[d].copy() for d in DOFS},
        sp, tmax, window, kind, metadata, counts,
    )


def review_seconds_for_10min(folder: str | os.PathLike[str] | None = None) -> float:
    """Write a synthetic 10-minute log (10 Hz control/thrusters/nodes, truth every 0.1 s, ~200 CAN
    frames/s) and time ``review`` (read + build + write .rrd, no viewer) on it; seconds."""
    import tempfile

    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        log = Path(tmp) / "ten-minutes.mcap"
        write_synthetic_log(log, 600.0, nodes_hz=10.0, can_per_s=200.0)
        t0 = time.perf_counter()
        review(log, Path(tmp) / "ten-minutes.rrd", spawn=False)
        return time.perf_counter() - t0
