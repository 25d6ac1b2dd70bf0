"""Synthetic but realistic run logs for the review and log-metrics tests.

The log is written with drivers.recorder.Recorder (:func:`write_synthetic_log`) on
the link keys snorkel/<vehicle-id>/{control,thrusters,nodes,bus,mode,events,truth,can} with
the real protobuf messages, truth at every control instant, and the 'run' metadata record
that hil.log_metrics documents.  The returned SyntheticRun holds the arrays written.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

DOFS = ("surge", "heave", "yaw")
THRUSTER_NAMES = ("port", "stbd", "vfwd", "vaft")

VEHICLE_ID = "fixture-7"
KINDS = ("control", "thrusters", "nodes", "bus", "mode", "events", "truth", "can")


def run_log(
    folder: Path, duration_s: float = 30.0, *, omit: Iterable[str] = (), name: str = "run.mcap", **kw
) -> SyntheticRun:
    """Write a synthetic run log into ``folder``; ``omit`` drops link kinds (e.g. ("truth",))."""
    return write_synthetic_log(folder / name, duration_s, vehicle_id=VEHICLE_ID, omit=omit, **kw)


def topic(kind: str) -> str:
    from drivers.link.keys import key

    return key(VEHICLE_ID, kind)


# ---- the synthetic run log ----------------------------------------------------------------------


@dataclass
class SyntheticRun:
    """A synthetic run and the arrays that were written into its log."""

    path: str
    vehicle_id: str
    t: np.ndarray  # control instants (sim s)
    x_d: dict[str, np.ndarray]  # reference position per DOF
    v_d: dict[str, np.ndarray]
    true_pos: dict[str, np.ndarray]  # surge distance / depth / unwrapped yaw (truth)
    true_vel: dict[str, np.ndarray]  # u / w / r (truth)
    measured_pos: dict[str, np.ndarray]  # the vehicle's measured position per DOF (control channel)
    setpoints: np.ndarray  # (n, 4) limited setpoints, port stbd vfwd vaft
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
    vehicle_toml: bytes | None = None,
) -> SyntheticRun:
    """Write a realistic-looking run log with :class:`drivers.recorder.Recorder`.

    Topics are the link keys ``snorkel/<vehicle_id>/<kind>`` with their real
    messages: control, thrusters, nodes, bus, mode, events, truth (every
    control instant) and can (``can_per_s`` frames per second).  ``omit`` drops
    kinds (e.g. ``("truth",)``) to make incomplete logs.  The run's vehicle config is attached as
    a run attaches it (``configs/vehicle.toml``; ``vehicle_toml`` replaces its text, ``b""``:
    none).  The dynamics are made
    up (first-order tracking of square / triangle / sine references), the
    thrust limits and the allocation are the real ones.
    """
    from drivers import proto
    from drivers.link.keys import key
    from drivers.recorder import Recorder
    from hil.config import CONFIG_DIR, load_thrusters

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
    measured = {d: np.zeros(n) for d in DOFS}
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
    demand = np.stack(
        [
            0.5 * tau["surge"] + tau["yaw"] / (2 * arm),
            0.5 * tau["surge"] - tau["yaw"] / (2 * arm),
            0.5 * tau["heave"],
            0.5 * tau["heave"],
        ],
        axis=1,
    )
    sp = np.clip(demand, -tmax, tmax)
    sat = np.abs(sp) >= tmax - 1e-6
    applied_tau = {"surge": sp[:, 0] + sp[:, 1], "heave": sp[:, 2] + sp[:, 3], "yaw": arm * (sp[:, 0] - sp[:, 1])}

    md_run = {
        "scenario": "synthetic-yaw-square",
        "controller": "afsm",
        "controllers": "surge=pi,heave=pi,yaw=afsm",
        "transport": "lockstep",
        "seed": str(seed),
        "plant": "tank",
        "control_period_s": repr(period_s),
        "adaptation_window_s": repr(window),
        "thrust_max_N": repr(tmax),
        "sim_s": repr(n * period_s),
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
    can_names = (
        [("THR_SETPOINT_" + m.upper(), 0x100 + i, "tx") for i, m in enumerate(THRUSTER_NAMES)]
        + [("THR_STATUS_" + m.upper(), 0x180 + i, "rx") for i, m in enumerate(THRUSTER_NAMES)]
        + [
            ("GYRO_RATES", 0x200, "rx"),
            ("HMR3000_ATTITUDE", 0x210, "rx"),
            ("PRESSURE_DEPTH", 0x220, "rx"),
            ("DVL_VELOCITY", 0x230, "rx"),
        ]
    )
    cf = proto.CanFrame()
    with Recorder(path, metadata) as rec:
        vehicle = (CONFIG_DIR / "vehicle.toml").read_bytes() if vehicle_toml is None else vehicle_toml
        if vehicle:
            rec.add_attachment("configs/vehicle.toml", vehicle, "application/toml")

        def put(k: str, msg: Any, lt: int) -> None:
            if k in omit:
                return
            rec.write(topic[k], msg, lt, lt)
            counts[k] += 1

        def event(text: str, sev: str, src: str, sim: float, lt: int) -> None:
            put("events", proto.Event(stamp_ns=lt, sim_time_s=sim, source=src, severity=sev, text=text), lt)

        event("run started: synthetic-yaw-square", "info", "station", 0.0, t0_ns - 1_000_000)
        put(
            "mode",
            proto.Mode(
                stamp_ns=t0_ns, sim_time_s=0.0, mode="armed", reason="headless", scenario="synthetic-yaw-square"
            ),
            t0_ns,
        )
        for k in range(n):
            tk = float(t[k])
            lt = t0_ns + int(round(tk * 1e9 / 8.0))  # lockstep: 8x faster than real time
            put(
                "truth",
                proto.TruthState(
                    stamp_ns=lt,
                    sim_time_s=tk,
                    x_m=xs[k],
                    y_m=ys[k],
                    depth_m=pos["heave"][k],
                    heading_rad=heading[k],
                    yaw_unwrapped_rad=pos["yaw"][k],
                    u_m_s=vel["surge"][k],
                    v_m_s=0.0,
                    w_m_s=vel["heave"][k],
                    r_rad_s=vel["yaw"][k],
                    prop_speed_rad_s=list(np.sign(sp[k]) * np.sqrt(np.abs(sp[k]) / tmax) * 314.0),
                    thrust_N=list(sp[k]),
                    thruster_names=list(THRUSTER_NAMES),
                    surge_distance_m=surge_dist[k],
                    contact={"surface": False, "bottom": False, "wall": bool(abs(xs[k]) >= 0.6 or abs(ys[k]) >= 0.6)},
                ),
                lt,
            )
            c = proto.Control(stamp_ns=lt + 200_000, sim_time_s=tk, step=k)
            for d in DOFS:
                measured[d][k] = pos[d][k] + rng.normal(0, 0.002)
                c.dofs.add(
                    dof=d,
                    controller=ctl.get(d, "pi"),
                    reference_position=x_d[d][k],
                    reference_velocity=v_d[d][k],
                    measured_position=measured[d][k],
                    measured_velocity=vel[d][k] + rng.normal(0, 0.002),
                    position_error=x_d[d][k] - pos[d][k],
                    velocity_error=v_d[d][k] - vel[d][k],
                    sliding_surface=(v_d[d][k] - vel[d][k]) + 0.5 * (x_d[d][k] - pos[d][k]),
                    tau_demand=tau[d][k],
                    tau_applied=applied_tau[d][k],
                    saturated=bool(sat[k, 0] | sat[k, 1]) if d != "heave" else bool(sat[k, 2]),
                    f_hat=0.1 * math.sin(0.05 * tk) if ctl.get(d) == "afsm" else 0.0,
                    g_hat=1.0 + 0.05 * math.cos(0.03 * tk) if ctl.get(d) == "afsm" else 0.0,
                    theta_f_norm=0.5 * (1 - math.exp(-tk / 30)) if ctl.get(d) == "afsm" else 0.0,
                    theta_g_norm=0.2 * (1 - math.exp(-tk / 60)) if ctl.get(d) == "afsm" else 0.0,
                )
            put("control", c, lt + 300_000)
            th = proto.Thrusters(stamp_ns=lt + 200_000, sim_time_s=tk)
            for i, m in enumerate(THRUSTER_NAMES):
                th.thrusters.add(
                    name=m,
                    thrust_setpoint_N=sp[k, i],
                    thrust_applied_N=sp[k, i] * 0.9,
                    prop_speed_rad_s=314.0 * math.sqrt(abs(sp[k, i]) / tmax),
                    current_A=abs(sp[k, i]) / 0.27 / 48.0,
                    saturated=bool(sat[k, i]),
                )
            put("thrusters", th, lt + 350_000)
            if k % node_every == 0:
                nh = proto.NodeHealth(stamp_ns=lt, sim_time_s=tk)
                for j, name in enumerate(nodes):
                    stale = name == "dvl" and 0.4 < (tk / max(duration_s, 1e-9)) < 0.45
                    nh.nodes.add(
                        name=name,
                        node_id=j + 1,
                        state="stale" if stale else "ok",
                        heartbeat_age_s=0.6 if stale else 0.05 + 0.01 * (j % 3),
                        bad_frames=k // 500,
                    )
                put("nodes", nh, lt + 400_000)
            if k % bus_every == 0:
                put(
                    "bus",
                    proto.BusStats(
                        stamp_ns=lt,
                        sim_time_s=tk,
                        frames_rx=frames_rx,
                        frames_tx=frames_tx,
                        bad_frames_by_kind={"crc": k // 1000, "short": 0},
                        bus_load_percent=18.0 + rng.normal(0, 0.5),
                        transport="vcan",
                    ),
                    lt + 450_000,
                )
                put(
                    "mode",
                    proto.Mode(
                        stamp_ns=lt,
                        sim_time_s=tk,
                        mode="armed",
                        reason="headless",
                        scenario="synthetic-yaw-square",
                        scenario_progress=k / n,
                    ),
                    lt + 460_000,
                )
            if k == n // 2:
                event("dvl heartbeat late", "warning", "dvl", tk, lt + 500_000)
            if sat[k].any() and (k == 0 or not sat[k - 1].any()):
                event(
                    f"thrust saturated ({', '.join(m for m, s in zip(THRUSTER_NAMES, sat[k]) if s)})",
                    "debug",
                    "vehicle",
                    tk,
                    lt + 500_000,
                )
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
        put(
            "mode",
            proto.Mode(
                stamp_ns=tend,
                sim_time_s=n * period_s,
                mode="disarmed",
                reason="scenario finished",
                scenario="synthetic-yaw-square",
                scenario_progress=1.0,
            ),
            tend,
        )
        event("run finished", "info", "station", 0.0, tend + 1_000_000)
    return SyntheticRun(
        str(path),
        vehicle_id,
        t,
        x_d,
        v_d,
        {d: pos[d].copy() for d in DOFS},
        {d: vel[d].copy() for d in DOFS},
        measured,
        sp,
        tmax,
        window,
        kind,
        metadata,
        counts,
    )


def copy_log(src: Path, dst: Path, keep, metadata=lambda name, d: d, renumber: bool = False) -> int:
    """``src`` rewritten to ``dst`` (through mcap's own reader and writer) with only the messages
    ``keep(topic, sequence, index)`` accepts (index: the message's place on its channel) and each
    metadata record through ``metadata``; ``renumber``: the vehicle's numbered record (``can`` and
    ``vehicle_input``) closes up over what was left out, as if it had never been recorded.
    Returns how many messages were left out."""
    from bisect import bisect_left

    from mcap.reader import make_reader
    from mcap.writer import Writer

    numbered = ("/can", "/vehicle_input")
    with open(src, "rb") as f:
        r = make_reader(f)
        index: dict[int, int] = {}
        dropped: list[int] = []
        for _, ch, m in r.iter_messages(log_time_order=False):
            i = index[ch.id] = index.get(ch.id, -1) + 1
            if not keep(ch.topic, m.sequence, i) and ch.topic.endswith(numbered):
                dropped.append(m.sequence)
    dropped.sort()
    left_out = 0
    with open(src, "rb") as f, open(dst, "wb") as g:
        r = make_reader(f)
        w = Writer(g)
        w.start()
        summary = r.get_summary()
        sids = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        cids = {
            cid: w.register_channel(c.topic, c.message_encoding, sids[c.schema_id], dict(c.metadata))
            for cid, c in summary.channels.items()
        }
        index = {}
        for _, ch, m in r.iter_messages(log_time_order=False):
            i = index[ch.id] = index.get(ch.id, -1) + 1
            if not keep(ch.topic, m.sequence, i):
                left_out += 1
                continue
            seq = m.sequence
            if renumber and ch.topic.endswith(numbered):
                seq -= bisect_left(dropped, seq)
            w.add_message(cids[ch.id], m.log_time, m.data, m.publish_time, seq)
        for md in r.iter_metadata():
            w.add_metadata(md.name, metadata(md.name, dict(md.metadata)))
        for a in r.iter_attachments():
            w.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
        w.finish()
    return left_out
