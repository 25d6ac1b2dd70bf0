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
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drivers.errors import LogError
from station.viewer_privacy import viewer_environment

__all__ = [
    "ReviewData",
    "ReviewResult",
    "load_review_data",
    "build_blueprint",
    "send_recording",
    "review",
    "has_display",
    "SCHEMAS",
]

DOFS = ("surge", "heave", "yaw")
THRUSTER_NAMES = ("port", "stbd", "vfwd", "vaft")
#: the log's attached vehicle config: the tank ([tank]) and the vehicle's size ([rigid_body])
VEHICLE_CONFIG = "configs/vehicle.toml"
NODE_STATES = {"ok": 0.0, "stale": 1.0, "lost": 2.0, "fault": 3.0}
MODE_CODES = {"disarmed": 0.0, "armed": 1.0, "failsafe": 2.0}
LEVELS = {"debug": "DEBUG", "info": "INFO", "warning": "WARN", "warn": "WARN", "error": "ERROR", "critical": "CRITICAL"}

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
    "reference": (230, 159, 0),
    "measured": (0, 114, 178),
    "true": (0, 158, 115),
    "error": (213, 94, 0),
    "setpoint": (0, 114, 178),
    "applied": (0, 158, 115),
    "limit": (200, 0, 0),
    "f_hat": (0, 114, 178),
    "g_hat": (213, 94, 0),
    "theta_f_norm": (0, 158, 115),
    "theta_g_norm": (204, 121, 167),
}


# ---- reading -------------------------------------------------------------------------------


@dataclass
class _Series:
    sim: list[float] = field(default_factory=list)  # NaN = unknown, filled from log time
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


@dataclass(frozen=True)
class TankGeometry:
    """The tank and the vehicle's size, m, from the log's attached vehicle config."""

    radius_m: float
    depth_m: float
    vehicle_size_m: tuple[float, float, float]  # length x beam x height


def _tank_geometry(path: str | os.PathLike[str], notes: list[str]) -> TankGeometry | None:
    """From the log's attachment ``configs/vehicle.toml`` ([tank], [rigid_body]); None (and a note)
    when the log has none or it does not say."""
    import tomllib

    from drivers import logread

    raw = logread.attachment(path, VEHICLE_CONFIG)
    if raw is None:
        notes.append(f"no {VEHICLE_CONFIG} attached to the log: the 3D view has no tank walls")
        return None
    try:
        cfg = tomllib.loads(raw.decode("utf-8"))
        tank, rb = cfg["tank"], cfg["rigid_body"]
        return TankGeometry(
            float(tank["radius_m"]),
            float(tank["depth_m"]),
            (float(rb["length_m"]), float(rb["beam_m"]), float(rb["height_m"])),
        )
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, KeyError, TypeError, ValueError) as err:
        notes.append(
            f"the log's {VEHICLE_CONFIG} gives no tank geometry ({type(err).__name__}: {err}): "
            "the 3D view has no tank walls"
        )
        return None


@dataclass
class ReviewData:
    """What the recording is built from (plain arrays and lists)."""

    path: str
    topics: dict[str, str]  # kind -> topic used
    counts: dict[str, int]  # kind -> messages read
    metadata: dict[str, dict[str, str]]
    channels: list[tuple[str, str, int]]  # (topic, schema, count) of the whole log
    series: dict[str, _Series]  # entity path -> scalar series
    texts: dict[str, _Texts]  # entity path -> text log
    pose: dict[str, np.ndarray]  # sim, log, x, y, depth, heading (truth)
    thrust_max_N: float | None  # None: the log does not state it
    thrust_max_source: str
    thrusters: list[str]
    nodes: list[str]
    control_sim: np.ndarray
    control_log: np.ndarray
    notes: list[str]
    tank: TankGeometry | None = None  # None: the log has no vehicle config attached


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


def _thrust_limit(metadata: Mapping[str, Mapping[str, str]]) -> tuple[float | None, str]:
    """The run's thrust limit, N, as its log states it (metadata ``run.thrust_max_N``); None when
    the log does not say (the review then draws no limit lines and says so in its notes)."""
    v = metadata.get("run", {}).get("thrust_max_N")
    if v is None:
        return None, "not in the log (metadata run.thrust_max_N)"
    try:
        return float(v), "metadata run.thrust_max_N"
    except ValueError:
        raise LogError(f"metadata run.thrust_max_N: expected a number, got {v!r}") from None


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
    for c in chans:  # `replay --out`: the replayed software beside the recorded one (docs/replay.md)
        if c.topic.rsplit("/", 1)[-1] in ("replay_control", "replay_thrusters"):
            topics[c.topic.rsplit("/", 1)[-1]] = c.topic
    counts_in_log = {c.topic: c.message_count for c in chans}
    for kind in REQUIRED:
        if kind not in topics or counts_in_log.get(topics[kind], 0) == 0 and inf.complete:
            raise _missing_error(path, kind, chans)
    for kind in ("truth", "thrusters", "nodes", "bus", "mode", "events"):
        if kind not in topics:
            notes.append(f"no {SCHEMAS[kind]} channel (snorkel/<id>/{kind}): its views are empty")
    kind_of = {t: k for k, t in topics.items()}
    thrust_max, thrust_src = _thrust_limit(inf.metadata)
    if thrust_max is None:
        notes.append("the log states no thrust limit (metadata run.thrust_max_N): no limit lines")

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
        elif kind == "replay_thrusters":
            for th in msg.thrusters:
                ser(f"/thrust/{th.name}/setpoint_replayed").add(msg.sim_time_s, lt, th.thrust_setpoint_N)
        elif kind == "replay_control":
            for d in msg.dofs:
                ser(f"/afsm/{d.dof}/f_hat_replayed").add(msg.sim_time_s, lt, d.f_hat)
                ser(f"/afsm/{d.dof}/g_hat_replayed").add(msg.sim_time_s, lt, d.g_hat)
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
            ser("/link/missed_step_fraction").add(nan, lt, msg.missed_step_fraction)
            ser("/link/since_last_telemetry_s").add(nan, lt, msg.since_last_telemetry_s)
        elif kind == "cmd":
            which = msg.WhichOneof("kind") or "?"
            body = getattr(msg, which) if which != "?" else None
            detail = str(body).replace("\n", " ").strip() if body is not None else ""
            txt("/events/commands").add(nan, lt, f"command {msg.id}: {which} {detail}".strip(), "INFO")
        elif kind == "reply":
            state = "applied" if msg.applied else "REJECTED"
            txt("/events/commands").add(
                nan, lt, f"reply {msg.id}: {state} {msg.reason}".strip(), "INFO" if msg.applied else "WARN"
            )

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
        str(path),
        topics,
        counts,
        inf.metadata,
        [(c.topic, c.schema_name, c.message_count) for c in chans],
        S,
        T,
        pose,
        thrust_max,
        thrust_src,
        thr_names,
        node_names,
        control_sim,
        control_log,
        notes,
        _tank_geometry(path, notes),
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
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[3, 2]), rrb.TimePanel(timeline="sim_time"), collapse_panels=False
    )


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
        rr.TimeColumn(
            "log_time",
            timestamp=np.asarray(list(log) if not isinstance(log, np.ndarray) else log, dtype=np.int64).astype(
                "datetime64[ns]"
            ),
        ),
    ]


def _markdown(data: ReviewData) -> str:
    lines = [f"# {Path(data.path).name}", "", "| topic | schema | messages |", "| --- | --- | --- |"]
    lines += [f"| `{t}` | `{s}` | {n} |" for t, s, n in data.channels]
    for name, kv in data.metadata.items():
        lines += ["", f"## metadata `{name}`", ""]
        lines += [f"- **{k}**: {v}" for k, v in kv.items()]
    limit = "unknown" if data.thrust_max_N is None else f"{data.thrust_max_N:g} N"
    lines += ["", f"thrust limit {limit} ({data.thrust_max_source})"]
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
    limits = () if data.thrust_max_N is None else (("max", data.thrust_max_N), ("min", -data.thrust_max_N))
    for name, v in limits:
        p = f"/thrust/limit/{name}"
        rec.send_columns(p, indexes=_indexes(np.array([t0, t1]), [l0, l1]), columns=rr.Scalars.columns(scalars=[v, v]))
        rec.log(p, rr.SeriesLines(names=f"limit {v:+.2f} N", colors=_COLORS["limit"], widths=1.0), static=True)
    for p, tx in data.texts.items():
        if not tx.text:
            continue
        sim = _fill_sim(tx.sim, tx.log, data)
        order = np.argsort(sim, kind="stable")
        rec.send_columns(
            p,
            indexes=_indexes(sim[order], np.asarray(tx.log, dtype=np.int64)[order]),
            columns=rr.TextLog.columns(text=[tx.text[i] for i in order], level=[tx.level[i] for i in order]),
        )
    # 3D: the tank (centre of the floor circle at x = y = 0, depth 0 = surface, z down) and the vehicle,
    # as big as the run's attached vehicle config says (neither drawn when the log has no such config)
    rec.log("/tank", rr.ViewCoordinates.RIGHT_HAND_Z_DOWN, static=True)
    tank = data.tank
    if tank is not None:
        r, depth = tank.radius_m, tank.depth_m
        rec.log(
            "/tank/walls",
            rr.Cylinders3D(
                lengths=[depth],
                radii=[r],
                centers=[[0.0, 0.0, depth / 2]],
                colors=[(80, 140, 200, 60)],
                fill_mode="MajorWireframe",
                labels=[f"tank {2 * r:g} m x {depth:g} m"],
            ),
            static=True,
        )
        rec.log("/tank/surface", rr.Boxes3D(half_sizes=[[r, r, 0.001]], colors=[(120, 180, 255, 40)]), static=True)
        half = [v / 2 for v in tank.vehicle_size_m]
        rec.log(
            "/tank/vehicle/body",
            rr.Boxes3D(half_sizes=[half], colors=[(250, 200, 40)], labels=["snorkel"], fill_mode="Solid"),
            static=True,
        )
    rec.log(
        "/tank/vehicle/forward",
        rr.Arrows3D(origins=[[0.0, 0.0, 0.0]], vectors=[[0.6, 0.0, 0.0]], colors=[(220, 60, 60)]),
        static=True,
    )
    if data.pose:
        P = data.pose
        sim = np.asarray(P["sim"], float)
        h = np.asarray(P["heading"], float)
        quat = np.stack([np.zeros_like(h), np.zeros_like(h), np.sin(h / 2), np.cos(h / 2)], axis=1)  # xyzw, about z
        rec.send_columns(
            "/tank/vehicle",
            indexes=_indexes(sim, P["log"]),
            columns=rr.Transform3D.columns(translation=np.stack([P["x"], P["y"], P["depth"]], axis=1), quaternion=quat),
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
    rrd: str | None  # the .rrd written, None if only spawned
    spawned: bool
    seconds: float  # read + build + write time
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
    return ReviewResult(
        str(log),
        str(out) if out is not None else None,
        do_spawn,
        time.perf_counter() - t_start,
        data.counts,
        data.notes,
    )
