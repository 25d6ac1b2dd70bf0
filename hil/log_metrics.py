"""Recompute a run's metrics from its MCAP log (`snorkel-hil log metrics LOG [--json]`).

:func:`metrics_from_log` returns the same object as `snorkel-hil run --json`
(``hil.runner.result_json``), computed with :func:`hil.metrics.dof_metrics`
from the recorded channels only -- the log holds what happened, never results.

What the log must contain (channels are found by schema; topics are the link
keys ``snorkel/<vehicle-id>/<kind>``):

``snorkel.Control`` (``.../control``), one message per control step, from step 0:
    ``sim_time_s`` (the control instant ``t_s``), and one ``DofControl`` per
    DOF ``surge``, ``heave``, ``yaw`` with ``reference_position`` (x_d) and
    ``reference_velocity`` (v_d), ``measured_position`` (the vehicle's own position: the
    ``position_error_measured`` metric) and, with ``measured=True``, ``measured_velocity``
    (the vehicle's sensor signals stand for the truth).
``snorkel.TruthState`` (``.../truth``), at every control instant (same ``sim_time_s``):
    surge: ``surge_distance_m`` if the schema has that field (the world's
    ``TruthSample.surge_distance_m``), otherwise the trapezoid integral of
    ``u_m_s`` over ``sim_time_s`` from the first sample (an approximation:
    the world integrates at its 10 ms plant step; a ``LogWarning`` says so);
    heave: ``depth_m``; yaw: ``yaw_unwrapped_rad``; velocities ``u_m_s``,
    ``w_m_s``, ``r_rad_s``.
``snorkel.Thrusters`` (``.../thrusters``), at every control instant:
    ``thrust_setpoint_N`` of ``port``, ``stbd``, ``vfwd``, ``vaft`` (by name,
    else in that order) = the setpoints *after limits* that went on the bus
    (``ControlStep.setpoints_N``).
MCAP metadata record ``run`` (string values):
    required ``scenario``, ``controller``, ``transport``, ``adaptation_window_s``,
    ``position_kind_surge|heave|yaw`` (``position`` or ``velocity``, the
    reference kind of each DOF; also accepted: ``position_kind`` as JSON
    ``{"yaw": "position", ...}`` or ``surge=velocity,heave=position,...``);
    optional ``thrust_max_N`` (default: ``configs/thrusters.toml``, with a
    warning), ``control_period_s`` (default: median step of the control
    times), ``wall_s`` (else null), ``controllers`` (``surge=pi,heave=pi,yaw=afsm``
    or JSON), ``seed``, ``plant``, ``bus_frames``.
MCAP metadata record ``run_end`` (optional, written when the run ends; hil/run_log.py): its keys
    (``wall_s``, ``bus_frames``, ``steps``) are read as if they were in ``run``.

Rules (as ``hil.record.RunRecord``): for a ``velocity`` reference the
position is the true position minus its value at the first control
instant; yaw errors are wrapped when yaw's reference is a position;
``sim_s`` = number of control steps x control period.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from hil.errors import LogError

__all__ = ["metrics_from_log", "LogWarning", "arrays_from_log", "REQUIRED_RUN_METADATA"]

DOFS = ("surge", "heave", "yaw")
THRUSTER_NAMES = ("port", "stbd", "vfwd", "vaft")
REQUIRED_RUN_METADATA = ("scenario", "controller", "transport", "adaptation_window_s")
_SCHEMA = {"control": "snorkel.Control", "truth": "snorkel.TruthState", "thrusters": "snorkel.Thrusters"}


class LogWarning(UserWarning):
    """The log allows the metrics, but something in them is approximate or assumed."""


def _parse_map(name: str, v: str) -> dict[str, str]:
    v = v.strip()
    if v.startswith("{"):
        try:
            d = json.loads(v)
        except ValueError as err:
            raise LogError(f"metadata run.{name}: not valid JSON ({err}): {v!r}") from None
        return {str(k): str(x) for k, x in d.items()}
    out = {}
    for part in v.split(","):
        k, sep, x = part.partition("=")
        if not sep:
            raise LogError(f"metadata run.{name}: expected 'dof=value,...' or JSON, got {v!r}")
        out[k.strip()] = x.strip()
    return out


def _number(run: Mapping[str, str], key: str, path: Any) -> float:
    try:
        return float(run[key])
    except ValueError:
        raise LogError(f"{path}: metadata run.{key}: expected a number, got {run[key]!r}") from None


def _position_kind(run: Mapping[str, str], path: Any) -> dict[str, str]:
    kinds: dict[str, str] = {}
    if "position_kind" in run:
        kinds.update(_parse_map("position_kind", run["position_kind"]))
    for d in DOFS:
        for k in (f"position_kind_{d}", f"position_kind.{d}"):
            if k in run:
                kinds[d] = run[k]
    missing = [d for d in DOFS if d not in kinds]
    if missing:
        raise LogError(
            f"{path}: metadata run has no position kind for {', '.join(missing)} "
            f"(expected keys position_kind_surge, position_kind_heave, position_kind_yaw = position|velocity)"
        )
    bad = {d: k for d, k in kinds.items() if d in DOFS and k not in ("position", "velocity")}
    if bad:
        raise LogError(f"{path}: metadata run position_kind: expected position or velocity, got {bad}")
    return {d: kinds[d] for d in DOFS}


def _match(t_ref: np.ndarray, t: np.ndarray, tol: float) -> np.ndarray:
    """Index into ``t`` (sorted) of the sample at each ``t_ref`` instant, -1 where none within ``tol``."""
    if len(t) == 0:
        return np.full(len(t_ref), -1)
    i = np.clip(np.searchsorted(t, t_ref), 0, len(t) - 1)
    j = np.clip(i - 1, 0, len(t) - 1)
    pick = np.where(np.abs(t[j] - t_ref) <= np.abs(t[i] - t_ref), j, i)
    return np.where(np.abs(t[pick] - t_ref) <= tol, pick, -1)


def _dedupe(t: list[float], rows: list[Any]) -> tuple[np.ndarray, list[Any]]:
    """Sort by time, keep the last message of each instant."""
    order = sorted(range(len(t)), key=lambda k: (t[k], k))
    tt: list[float] = []
    rr: list[Any] = []
    for k in order:
        if tt and t[k] == tt[-1]:
            rr[-1] = rows[k]
        else:
            tt.append(t[k])
            rr.append(rows[k])
    return np.asarray(tt, dtype=float), rr


def arrays_from_log(path: str | os.PathLike[str], measured: bool = False) -> dict[str, Any]:
    """The per-control-step arrays the metrics are computed from, read from the log.

    Returns ``{"t", "x_d", "v_d", "x", "v" (dicts per DOF), "setpoints" (n, 4),
    "thrust_max_N", "window_s", "position_kind", "period_s", "run" (metadata)}``.
    """
    from drivers import logread

    inf = logread.info(path)
    by_schema: dict[str, list[str]] = {}
    for c in inf.channels:
        if c.message_count or not inf.complete:
            by_schema.setdefault(c.schema_name, []).append(c.topic)
    topics: dict[str, str] = {}
    need = ("control", "thrusters") if measured else ("control", "truth", "thrusters")
    missing = []
    for kind in need:
        cands = by_schema.get(_SCHEMA[kind], [])
        if not cands:
            missing.append(f"{_SCHEMA[kind]} (snorkel/<vehicle-id>/{kind})")
            continue
        topics[kind] = next((t for t in cands if t.rsplit("/", 1)[-1] == kind), cands[0])
    run = dict(inf.metadata.get("run", {}))
    run.update(inf.metadata.get("run_end", {}))  # written when the run ended (wall_s, bus_frames)
    md_missing = [k for k in REQUIRED_RUN_METADATA if k not in run]
    if missing or md_missing or "run" not in inf.metadata:
        present = ", ".join(f"{c.topic} [{c.schema_name}, {c.message_count}]" for c in inf.channels) or "none"
        parts = []
        if missing:
            parts.append("no messages on " + ", ".join(missing))
        if "run" not in inf.metadata:
            parts.append(f"no 'run' metadata record (records: {', '.join(inf.metadata) or 'none'})")
        elif md_missing:
            parts.append("metadata run lacks " + ", ".join(md_missing))
        raise LogError(f"{path}: cannot recompute the metrics: {'; '.join(parts)}; channels present: {present}")
    kinds = _position_kind(run, path)
    window = _number(run, "adaptation_window_s", path)
    if "thrust_max_N" in run:
        tmax = _number(run, "thrust_max_N", path)
    else:
        from hil.config import load_thrusters

        tmax = float(load_thrusters().thrust_max_N)
        warnings.warn(
            f"{path}: metadata run has no thrust_max_N; using configs/thrusters.toml ({tmax:g} N)",
            LogWarning,
            stacklevel=2,
        )

    ct: list[float] = []
    crow: list[Any] = []
    tt: list[float] = []
    trow: list[Any] = []
    st: list[float] = []
    srow: list[Any] = []
    has_sd = None
    kind_of = {t: k for k, t in topics.items()}
    for m in logread.iter_messages(path, list(topics.values()), damaged_ok=True):
        k = kind_of[m.topic]
        msg = m.message
        if k == "control":
            d = {x.dof: x for x in msg.dofs}
            absent = [x for x in DOFS if x not in d]
            if absent:
                raise LogError(
                    f"{path}: control message at t={msg.sim_time_s:.3f} s has no DofControl for "
                    f"{', '.join(absent)} (has {', '.join(d) or 'none'})"
                )
            row = tuple(
                (d[x].reference_position, d[x].reference_velocity, d[x].measured_position, d[x].measured_velocity)
                for x in DOFS
            )
            ct.append(msg.sim_time_s)
            crow.append(row)
        elif k == "truth":
            if has_sd is None:
                has_sd = "surge_distance_m" in msg.DESCRIPTOR.fields_by_name
            tt.append(msg.sim_time_s)
            trow.append(
                (
                    msg.surge_distance_m if has_sd else np.nan,
                    msg.depth_m,
                    msg.yaw_unwrapped_rad,
                    msg.u_m_s,
                    msg.w_m_s,
                    msg.r_rad_s,
                )
            )
        else:
            names = [th.name for th in msg.thrusters]
            vals = {th.name: th.thrust_setpoint_N for th in msg.thrusters}
            if all(n in vals for n in THRUSTER_NAMES):
                row4 = tuple(vals[n] for n in THRUSTER_NAMES)
            elif len(msg.thrusters) == 4 and not any(names):
                row4 = tuple(th.thrust_setpoint_N for th in msg.thrusters)
            else:
                raise LogError(
                    f"{path}: thrusters message at t={msg.sim_time_s:.3f} s has thrusters "
                    f"{names}, expected {list(THRUSTER_NAMES)}"
                )
            st.append(msg.sim_time_s)
            srow.append(row4)
    if not ct:
        raise LogError(f"{path}: cannot recompute the metrics: no messages on snorkel.Control")
    t, crow = _dedupe(ct, crow)
    if len(t) >= 2:
        period = float(np.median(np.diff(t)))
    if "control_period_s" in run:
        period = _number(run, "control_period_s", path)
    elif len(t) < 2:
        raise LogError(f"{path}: one control message only and no metadata run.control_period_s")
    tol = min(1e-3, period / 4)
    if abs(t[0]) > tol:
        warnings.warn(
            f"{path}: the first control message is at t={t[0]:.3f} s, not at step 0: the recording "
            "started late; velocity-reference positions are taken from there",
            LogWarning,
            stacklevel=2,
        )
    C = np.asarray(crow, dtype=float)  # (n, 3, 4): x_d, v_d, measured x, measured v
    x_d = {d: C[:, i, 0] for i, d in enumerate(DOFS)}
    v_d = {d: C[:, i, 1] for i, d in enumerate(DOFS)}

    def aligned(name: str, tk: list[float], rows: list[Any]) -> np.ndarray:
        ts, rows = _dedupe(tk, rows)
        idx = _match(t, ts, tol)
        if (idx < 0).any():
            bad = np.flatnonzero(idx < 0)
            raise LogError(
                f"{path}: {name} is missing at {len(bad)} of {len(t)} control instants "
                f"(first at t={t[bad[0]]:.3f} s); {name} must be recorded at every control instant"
            )
        return np.asarray(rows, dtype=float)[idx]

    sp = aligned(f"{_SCHEMA['thrusters']} (thrust setpoints)", st, srow)
    x_meas = {d: C[:, i, 2] for i, d in enumerate(DOFS)}  # the vehicle's own position (RunRecord x_meas)
    if measured:
        x = {d: C[:, i, 2] for i, d in enumerate(DOFS)}
        v = {d: C[:, i, 3] for i, d in enumerate(DOFS)}
    else:
        ts_sorted, _ = _dedupe(tt, trow)
        T = aligned(_SCHEMA["truth"], tt, trow)
        if not has_sd:
            # surge distance = trapezoid integral of u over the truth samples, from the first one
            Tall = np.asarray(_dedupe(tt, trow)[1], dtype=float)
            u = Tall[:, 3]
            dist = np.concatenate([[0.0], np.cumsum(0.5 * (u[1:] + u[:-1]) * np.diff(ts_sorted))])
            T[:, 0] = dist[_match(t, ts_sorted, tol)]
            warnings.warn(
                f"{path}: TruthState has no surge_distance_m; surge distance = trapezoid integral of "
                "u_m_s at the truth samples (approximate)",
                LogWarning,
                stacklevel=2,
            )
        pos = {"surge": T[:, 0], "heave": T[:, 1], "yaw": T[:, 2]}
        x = {d: (pos[d] if kinds[d] == "position" else pos[d] - pos[d][0]) for d in DOFS}
        v = {"surge": T[:, 3], "heave": T[:, 4], "yaw": T[:, 5]}
    return {
        "t": t,
        "x_d": x_d,
        "v_d": v_d,
        "x": x,
        "v": v,
        "x_meas": x_meas,
        "setpoints": sp,
        "thrust_max_N": tmax,
        "window_s": window,
        "position_kind": kinds,
        "period_s": period,
        "run": run,
    }


def metrics_from_log(path: str | os.PathLike[str], measured: bool = False) -> dict[str, Any]:
    """The `snorkel-hil run --json` object of the run recorded in ``path``, recomputed from the log."""
    from hil.metrics import dof_metrics, no_norms

    a = arrays_from_log(path, measured=measured)
    run = a["run"]
    reason = no_norms(a["t"], a["window_s"])  # a run quit within its adaptation window: none
    dofs = (
        {}
        if reason is not None
        else {
            d: dof_metrics(
                a["t"],
                a["x_d"][d],
                a["v_d"][d],
                a["x"][d],
                a["v"][d],
                a["setpoints"],
                a["thrust_max_N"],
                d,
                a["window_s"],
                angular_position=(d == "yaw" and a["position_kind"][d] == "position"),
                x_meas=a["x_meas"][d],
            )
            for d in DOFS
        }
    )
    out: dict[str, Any] = {"scenario": run["scenario"], "controller": run["controller"]}
    if "controllers" in run:
        out["controllers"] = _parse_map("controllers", run["controllers"])
    out["transport"] = run["transport"]
    if "seed" in run:
        try:
            out["seed"] = int(run["seed"])
        except ValueError:
            out["seed"] = run["seed"]
    if "plant" in run:
        out["plant"] = run["plant"]
    out["sim_s"] = len(a["t"]) * a["period_s"]
    out["wall_s"] = _number(run, "wall_s", path) if "wall_s" in run else None
    out["dofs"] = dofs
    if reason is not None:
        out["no_metrics"] = reason
    if "bus_frames" in run and run["transport"] != "inproc":
        out["bus_frames"] = int(_number(run, "bus_frames", path))
    return out
