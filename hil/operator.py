"""Operator commands applied to the vehicle software: validate fully, then apply, or change
nothing and say why (issue 4). Pure: no Zenoh here; drivers.link.commands calls `apply`."""

from __future__ import annotations

import math
from typing import Any

from hil.config import DOFS, UNITS, ReferenceSpec
from hil.controllers import NAMES as CONTROLLERS
from hil.vehicle import VehicleSoftware

DEG = math.pi / 180.0
#: Table 10 presets, one per paper scenario of configs/scenarios/ (paper-*.toml, the one source of
#: the numbers): name -> (dof, kind, shape, amplitude SI, offset SI, frequency Hz) of its test DOF.
PRESET_SCENARIOS = (
    "paper-5.1-square",
    "paper-5.1-triangle",
    "paper-5.2-square",
    "paper-5.2-triangle",
    "paper-5.3-square",
)
#: Short names kept for scripts written before the presets were named like the scenarios.
PRESET_ALIASES = {
    "yaw-rate-square": "paper-5.1-square",
    "yaw-rate-triangle": "paper-5.1-triangle",
    "yaw-square": "paper-5.2-square",
    "yaw-triangle": "paper-5.2-triangle",
    "depth-square": "paper-5.3-square",
}


def _load_presets() -> tuple[dict[str, tuple[str, str, str, float, float, float]], dict[str, str]]:
    from hil import config as C

    presets, labels = {}, {}
    for name in PRESET_SCENARIOS:
        sc = C.load_scenario(name)
        r = sc.reference_for(sc.test_dof)
        presets[name] = (sc.test_dof, r.kind, r.shape, r.amplitude, r.offset, r.frequency_hz)
        labels[name] = sc.description
    for alias, name in PRESET_ALIASES.items():
        presets[alias] = presets[name]
    return presets, labels


def _load_depth_band() -> tuple[float, float]:
    """The depth references (m) the operator may command: configs/vehicle.toml [tank]."""
    from hil import config as C

    tank = C.load_vehicle().tank
    return tank.reference_depth_min_m, tank.reference_depth_max_m


PRESETS, PRESET_LABELS = _load_presets()
DEPTH_MIN_M, DEPTH_MAX_M = _load_depth_band()
SHAPES = ("square", "triangle", "sine", "step", "ramp", "constant")
# amplitude limits per (dof, kind), SI
LIMITS = {
    ("yaw", "velocity"): 0.7,
    ("yaw", "position"): math.pi,
    ("heave", "position"): 0.75,
    ("heave", "velocity"): 0.3,
    ("surge", "velocity"): 0.5,
    ("surge", "position"): 0.5,
}
GAINS = {"Kp", "Ki", "lambda", "eta", "B"}


class Rejected(Exception):
    pass


def _reference(dof: str, shape: str, amplitude: float, offset: float, freq: float, kind: str) -> ReferenceSpec:
    if dof not in DOFS:
        raise Rejected(f"unknown dof '{dof}' (expected {', '.join(DOFS)})")
    if shape not in SHAPES:
        raise Rejected(f"unknown shape '{shape}' (expected {', '.join(SHAPES)})")
    for name, v in (("amplitude", amplitude), ("offset", offset), ("frequency_hz", freq)):
        if not math.isfinite(v):
            raise Rejected(f"{name} is not finite")
    lim = LIMITS[(dof, kind)]
    if abs(amplitude) > lim:
        raise Rejected(f"{dof} {kind} amplitude {amplitude:g} outside +-{lim:g} (SI)")
    if dof == "heave" and kind == "position":
        if not (DEPTH_MIN_M <= offset - abs(amplitude) and offset + abs(amplitude) <= DEPTH_MAX_M):
            raise Rejected(
                f"depth reference offset {offset:g} +- amplitude {abs(amplitude):g} m leaves the "
                f"tank's {DEPTH_MIN_M:g}..{DEPTH_MAX_M:g} m"
            )
    elif abs(offset) + abs(amplitude) > lim:
        raise Rejected(f"{dof} {kind} offset {offset:g} +- amplitude {abs(amplitude):g} outside +-{lim:g} (SI)")
    if not 0.0 <= freq <= 1.0:
        raise Rejected(f"frequency_hz {freq:g} outside 0..1")
    return ReferenceSpec(shape=shape, kind=kind, amplitude=amplitude, offset=offset, frequency_hz=freq)


def apply(v: VehicleSoftware, kind: str, fields: dict) -> str:
    """Apply one command; returns a note, raises Rejected(reason) with nothing changed."""
    if kind == "arm":
        if v.mode == "failsafe":
            raise Rejected("in failsafe: re-arm (rearm) is required")
        v.set_mode("armed", "operator arm")
        return "armed"
    if kind == "disarm":
        v.set_mode("disarmed", "operator disarm")
        return "disarmed"
    if kind == "emergency_stop":
        v.set_mode("disarmed", "emergency stop")
        return "emergency stop: all thrust zero"
    if kind == "rearm":
        v.set_mode("armed", "operator re-arm")
        return "re-armed"
    if kind == "select_controller":
        dof, ctl = fields.get("dof", ""), fields.get("controller", "")
        if dof not in DOFS:
            raise Rejected(f"unknown dof '{dof}' (expected {', '.join(DOFS)})")
        if ctl not in CONTROLLERS:
            raise Rejected(f"unknown controller '{ctl}' (expected {', '.join(CONTROLLERS)})")
        v.pilot.select(dof, ctl)
        return f"{dof} -> {ctl} (bumpless)"
    if kind == "set_reference":
        preset = fields.get("preset", "")
        if preset:
            if preset not in PRESETS:
                raise Rejected(f"unknown preset '{preset}' (expected {', '.join(PRESETS)})")
            dof, rk, shape, a, o, f = PRESETS[preset]
            spec = _reference(dof, shape, a, o, f, rk)
        else:
            dof = fields.get("dof", "")
            cur = v.pilot.channels[dof].reference.spec if dof in DOFS else None
            rk = cur.kind if cur else "velocity"
            spec = _reference(
                dof,
                fields.get("shape", ""),
                float(fields.get("amplitude", 0.0)),
                float(fields.get("offset", 0.0)),
                float(fields.get("frequency_hz", 0.0)),
                rk,
            )
        v.pilot.channels[dof].set_reference(spec)
        return f"{dof} reference: {spec.shape} {spec.kind}"
    if kind == "set_gain":
        dof, name, value = fields.get("dof", ""), fields.get("name", ""), float(fields.get("value", float("nan")))
        if dof not in DOFS:
            raise Rejected(f"unknown dof '{dof}'")
        if name not in GAINS:
            raise Rejected(f"unknown gain '{name}' (expected {', '.join(sorted(GAINS))})")
        if not (math.isfinite(value) and 0.0 < value < 1e4):
            raise Rejected(f"gain {name} value {value} outside (0, 1e4)")
        ctl = v.pilot.channels[dof].controllers[v.pilot.channels[dof].active]
        attr = {"Kp": "kp", "Ki": "ki", "lambda": "lam", "eta": "eta", "B": "B"}[name]
        if not hasattr(ctl, attr):
            raise Rejected(f"controller '{ctl.name}' of {dof} has no gain {name}")
        setattr(ctl, attr, value)
        return f"{dof}.{ctl.name}.{name} = {value:g}"
    raise Rejected(f"command '{kind}' is not handled by the vehicle")


def apply_command(v: VehicleSoftware, cmd) -> tuple[str, Any]:
    """Apply one operator ``snorkel.Command`` (drivers.proto) that changes the vehicle: returns
    (note, the Scenario started or None); raises Rejected with nothing changed.  The link applies
    what the station sends with it, replay what the vehicle recorded as applied (docs/replay.md).
    A started scenario begins at the references' clock (``scenario_time_s``; it waits while disarmed)."""
    kind = cmd.WhichOneof("kind")
    if kind == "start_scenario":
        sc, note = start_scenario(v, cmd.start_scenario.name, v.scenario_time_s)
        return note, sc
    if kind == "stop_scenario":
        return stop_scenario(v), None
    fields = {f.name: x for f, x in getattr(cmd, kind).ListFields()}
    return apply(v, kind, fields), None


def _controllers(text: str) -> dict[str, str]:
    """'afsm' (all DOFs) or 'yaw=afsm,heave=pi' (others keep the running law: not listed -> absent)."""
    if "=" not in text:
        if text not in CONTROLLERS:
            raise Rejected(f"unknown controller '{text}' (expected {', '.join(CONTROLLERS)})")
        return {d: text for d in DOFS}
    out = {}
    for part in text.split(","):
        dof, _, name = (x.strip() for x in part.partition("="))
        if dof not in DOFS:
            raise Rejected(f"unknown dof '{dof}' in '{part}' (expected {', '.join(DOFS)})")
        if name not in CONTROLLERS:
            raise Rejected(f"unknown controller '{name}' in '{part}' (expected {', '.join(CONTROLLERS)})")
        out[dof] = name
    return out


def start_scenario(v: VehicleSoftware, text: str, now_s: float):
    """`NAME` or `NAME:CONTROLLERS` (e.g. `paper-5.2-square:yaw=afsm`): the scenario's references
    (from configs/scenarios/NAME.toml, shifted to begin at now_s) and optionally controllers, all
    validated before anything changes. Returns (Scenario, note); raises Rejected."""
    from hil import config as C

    name, _, ctl_text = (text or "").strip().partition(":")
    names = C.scenario_names()
    if name not in names:
        raise Rejected(f"unknown scenario '{name}' (expected one of {', '.join(names)})")
    try:
        sc = C.load_scenario(name)
        ctls = _controllers(ctl_text) if ctl_text else None
    except C.ConfigError as err:
        raise Rejected(str(err)) from None
    refs = {}
    for d in DOFS:
        r = sc.reference_for(d)
        _reference(d, r.shape, r.amplitude, r.offset, r.frequency_hz, r.kind)  # the operator's limits
        refs[d] = r.model_copy(update={"start_s": now_s + r.start_s})
    for d in DOFS:  # validated: apply
        v.pilot.channels[d].set_reference(refs[d])
        if ctls is not None and d in ctls:
            v.pilot.select(d, ctls[d])
    note = f"scenario {name} started at t={now_s:.2f} s"
    if ctls is not None:
        note += " with " + ",".join(f"{d}={c}" for d, c in ctls.items())
    return sc, note


def stop_scenario(v: VehicleSoftware) -> str:
    """Hold: velocity references to zero, position references held where the reference is now."""
    specs = {}
    for d in DOFS:
        ref = v.pilot.channels[d].reference
        if ref.spec.kind == "position":
            x = ref.x_d
            if d == "heave":
                x = min(DEPTH_MAX_M, max(DEPTH_MIN_M, x))
            specs[d] = ReferenceSpec(shape="constant", kind="position", amplitude=0.0, offset=x)
        else:
            specs[d] = ReferenceSpec(shape="constant", kind="velocity", amplitude=0.0, offset=0.0)
    for d, spec in specs.items():
        v.pilot.channels[d].set_reference(spec)
    return "scenario stopped: holding (" + ", ".join(f"{d} {s.kind} {s.offset:.3g}" for d, s in specs.items()) + ")"


__all__ = ["PRESETS", "Rejected", "apply", "start_scenario", "stop_scenario", "UNITS"]
