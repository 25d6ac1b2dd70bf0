"""The software a replay runs: the recorded vehicle's settings (the log's metadata and the config
files attached to it), or a what-if variant (`--controller`, `--set KEY=VALUE` on
configs/controllers.toml, validated like the file).  Builds a :class:`hil.runner.Bench`; the
plant in it is never used (a replay has no world)."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil import config as C
from hil.errors import ConfigError, LogError, UsageError
from hil.replay.source import RecordedLog, recorded_controllers
from hil.runner import Bench, parse_controllers

ATTACHED = {
    "vehicle": "configs/vehicle.toml",
    "thrusters": "configs/thrusters.toml",
    "sensors": "configs/sensors.toml",
    "controllers": "configs/controllers.toml",
}


@dataclass
class ReplaySettings:
    bench: Bench
    what_if: list[str] = field(default_factory=list)  # what differs from the recorded software
    notes: list[str] = field(default_factory=list)
    n_steps: int | None = None  # steps the recorded run was asked for


def parse_set(items: list[str]) -> list[tuple[list[str], Any, str]]:
    """`--set KEY=VALUE` (dotted key of configs/controllers.toml, TOML value) -> (path, value, text)."""
    out = []
    for item in items:
        key, eq, raw = item.partition("=")
        if not eq or not key.strip() or not raw.strip():
            raise UsageError(f"--set {item!r}: expected KEY=VALUE, e.g. adaptation.yaw.r1=5.0")
        try:
            value = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            raise UsageError(
                f"--set {item!r}: value {raw.strip()!r} is not a TOML value (a number, a string in quotes, a [list])"
            ) from None
        out.append(([k.strip() for k in key.split(".")], value, item))
    return out


def apply_set(data: dict[str, Any], sets: list[tuple[list[str], Any, str]], label: str) -> C.ControllersConfig:
    """Change existing keys of the controllers TOML and validate it as the file is validated."""
    for path, value, item in sets:
        node: Any = data
        for i, k in enumerate(path):
            if not isinstance(node, dict) or k not in node:
                here = ".".join(path[:i]) or "(top level)"
                known = ", ".join(sorted(node)) if isinstance(node, dict) else "none: not a table"
                raise UsageError(
                    f"--set {item!r}: configs/controllers.toml has no key '{'.'.join(path[: i + 1])}' "
                    f"(keys under {here}: {known})"
                )
            if i == len(path) - 1:
                node[k] = value
            node = node[k]
    try:
        return C.load_model(Path(label), C.ControllersConfig, data)
    except ConfigError as err:
        raise UsageError(str(err)) from err


def _attached_toml(log: RecordedLog, what: str) -> tuple[dict[str, Any] | None, str]:
    blob = log.attachments.get(ATTACHED[what])
    if blob is None:
        return None, str(C.CONFIG_DIR / f"{what}.toml")
    label = f"{log.path}: attachment {ATTACHED[what]}"
    try:
        return tomllib.loads(blob.decode()), label
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise LogError(f"{label}: not valid TOML ({err})") from err


def _load(log: RecordedLog, what: str, model: type) -> Any:
    data, label = _attached_toml(log, what)
    if data is None:
        return C.load_model(Path(label), model)
    try:
        return C.load_model(Path(label), model, data)
    except ConfigError as err:
        raise LogError(str(err)) from err


def settings_for(
    log: RecordedLog, scenario: str | None = None, controller: str | None = None, sets: list[str] = ()
) -> ReplaySettings:
    """The Bench of the recorded vehicle, with the what-if changes applied."""
    notes: list[str] = []
    parsed_sets = parse_set(list(sets))
    meta = log.metadata
    if scenario is not None:
        try:
            sc = C.load_scenario(scenario)
        except ConfigError as err:
            raise UsageError(f"--scenario: {err}") from err
        if "scenario" in meta:
            notes.append(f"--scenario {sc.name} replaces the log's own scenario {meta['scenario'].get('name')!r}")
    elif "scenario" in meta and "json" in meta["scenario"]:
        try:
            sc = C.Scenario.model_validate_json(meta["scenario"]["json"])
        except ValueError as err:
            raise LogError(f"{log.path}: metadata scenario.json does not validate as a scenario ({err})") from err
    else:
        raise UsageError(
            f"{log.path}: the log names no scenario (a {log.kind} CAN log carries no metadata); give --scenario NAME"
        )
    try:
        truth = (
            C.TruthProfile.model_validate_json(meta["truth_profile"]["json"])
            if "truth_profile" in meta
            else C.load_plant(sc.plant)
        )
    except (ValueError, ConfigError) as err:  # never stepped: the vehicle does not know the plant
        raise LogError(f"{log.path}: metadata truth_profile does not validate ({err})") from err
    vehicle = _load(log, "vehicle", C.VehicleConfig)
    thrusters = _load(log, "thrusters", C.ThrustersConfig)
    sensors = _load(log, "sensors", C.SensorsConfig)
    data, label = _attached_toml(log, "controllers")
    if data is None:
        data = tomllib.loads((C.CONFIG_DIR / "controllers.toml").read_text())
        if log.kind == "mcap":
            notes.append("the log has no configs/controllers.toml attached: the current one is used")
    ctrl = apply_set(data, parsed_sets, label) if parsed_sets else _load(log, "controllers", C.ControllersConfig)
    period = log.run.get("control_period_s")
    if period is not None and float(period) != ctrl.control_period_s:
        ctrl = type(ctrl).model_validate({**ctrl.model_dump(by_alias=True), "control_period_s": float(period)})
    recorded = recorded_controllers(log)
    try:
        ctl = parse_controllers(controller) if controller else (recorded or parse_controllers(None))
    except ConfigError as err:
        raise UsageError(str(err)) from err
    what_if = [f"--set {s}" for _, _, s in parsed_sets]
    if controller and recorded is not None and ctl != recorded:  # a CAN log: --controller names its software
        what_if.append(f"--controller {controller}")
    seed = int(log.run.get("seed", sc.seed))
    bench = Bench(sc, truth, vehicle, thrusters, sensors, ctrl, ctl, seed)
    n = log.run.get("n_steps")
    return ReplaySettings(bench, what_if, notes, int(n) if n is not None else None)
