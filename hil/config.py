"""Typed, frozen configuration built once, at the edge, from the TOML files in configs/.

Every loader validates on load; a bad file raises ConfigError naming the file, the key,
what was expected and what was found. Nothing downstream re-reads TOML.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

import configs as _configs_pkg
from hil.errors import ConfigError

CONFIG_DIR = Path(_configs_pkg.__file__).resolve().parent
DOFS = ("surge", "heave", "yaw")
Dof = Literal["surge", "heave", "yaw"]

Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]


class Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


# ---------------------------------------------------------------- vehicle (nominal model)
class RigidBody(Frozen):
    dry_mass_kg: Pos
    length_m: Pos
    beam_m: Pos
    height_m: Pos
    yaw_inertia_rigid_kg_m2: Pos


class NominalModel(Frozen):
    """Table 3. Inertias include added mass."""

    surge_mass_kg: Pos
    sway_mass_kg: Pos
    heave_mass_kg: Pos
    yaw_inertia_kg_m2: Pos
    surge_drag_N_per_m2_s2: NonNeg
    sway_drag_N_per_m2_s2: NonNeg
    heave_drag_N_per_m2_s2: NonNeg
    yaw_drag_N_m_per_rad2_s2: NonNeg
    surge_coriolis_kg: NonNeg
    yaw_coriolis_kg: NonNeg
    net_buoyancy_N: Finite = 0.0


class Tank(Frozen):
    """The test tank the vehicle runs in: a vertical cylinder (centre of its floor circle at x = y = 0,
    depth 0 = the surface) and the depth references the operator may command in it."""

    radius_m: Pos
    depth_m: Pos
    reference_depth_min_m: NonNeg
    reference_depth_max_m: Pos

    @model_validator(mode="after")
    def _band_in_tank(self) -> Tank:
        if not self.reference_depth_min_m < self.reference_depth_max_m <= self.depth_m:
            raise ValueError(
                f"expected reference_depth_min_m < reference_depth_max_m <= depth_m, got "
                f"{self.reference_depth_min_m:g}, {self.reference_depth_max_m:g}, {self.depth_m:g}"
            )
        return self


class VehicleConfig(Frozen):
    rigid_body: RigidBody
    nominal: NominalModel
    tank: Tank


# ---------------------------------------------------------------- truth profiles
class PerDof(Frozen):
    surge: Annotated[float, Field(gt=0, le=10)] = 1.0
    sway: Annotated[float, Field(gt=0, le=10)] = 1.0
    heave: Annotated[float, Field(gt=0, le=10)] = 1.0
    yaw: Annotated[float, Field(gt=0, le=10)] = 1.0


def _per_dof(v: Any) -> Any:
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return {"surge": v, "sway": v, "heave": v, "yaw": v}
    return v


class TruthProfile(Frozen):
    """How the simulated vehicle really is, relative to the nominal model. Defaults = nominal."""

    name: str = "custom"
    description: str = ""
    added_mass_scale: PerDof = PerDof()  # scales the added part of each inertia only
    drag_scale: PerDof = PerDof()  # scales each square-drag coefficient
    thrust_coefficient_scale: Annotated[float, Field(gt=0, le=2)] = 1.0
    advance_speed_loss: Annotated[float, Field(ge=0, le=1)] = 0.0  # per m/s of inflow, fraction of max thrust
    tether_drag_N_per_m_s: Annotated[float, Field(ge=0, le=100)] = 0.0
    net_buoyancy_N: Annotated[float, Field(ge=-50, le=50)] = 0.0  # + floats up
    current_m_s: tuple[Finite, Finite, Finite] = (0.0, 0.0, 0.0)  # tank frame (north, east, down)
    skew_symmetric_coriolis: bool = True

    _norm_a = field_validator("added_mass_scale", mode="before")(classmethod(lambda cls, v: _per_dof(v)))
    _norm_d = field_validator("drag_scale", mode="before")(classmethod(lambda cls, v: _per_dof(v)))


# ---------------------------------------------------------------- thrusters
class ThrusterLimits(Frozen):
    supply_W: Pos
    electronics_W: NonNeg
    thrust_per_watt_N_per_W: Pos
    prop_speed_max_rad_s: Pos


class ThrusterModel(Frozen):
    speed_loop_time_constant_s: Pos
    lever_arm_m: Pos
    setpoint_timeout_s: Pos
    bus_voltage_V: Pos


class ThrusterSpec(Frozen):
    name: str
    axis: Literal["horizontal", "vertical"]
    side: Literal[-1, 0, 1]


class ThrustersConfig(Frozen):
    limits: ThrusterLimits
    model: ThrusterModel
    thruster: tuple[ThrusterSpec, ...]

    @model_validator(mode="after")
    def _four(self) -> ThrustersConfig:
        names = [t.name for t in self.thruster]
        if names != ["port", "stbd", "vfwd", "vaft"]:
            raise ValueError(f"expected thrusters ['port', 'stbd', 'vfwd', 'vaft'] in that order, got {names}")
        if self.limits.electronics_W >= self.limits.supply_W:
            raise ValueError("electronics_W must be below supply_W")
        return self

    @property
    def power_per_thruster_W(self) -> float:
        return (self.limits.supply_W - self.limits.electronics_W) / 4.0

    @property
    def thrust_max_N(self) -> float:
        """Per-thruster thrust limit that the 300 W supply allows (Section 4)."""
        return self.power_per_thruster_W * self.limits.thrust_per_watt_N_per_W

    @property
    def thrust_coefficient_N_s2(self) -> float:
        """C_t such that C_t * w_max^2 = thrust_max (N/(rad/s)^2)."""
        return self.thrust_max_N / self.limits.prop_speed_max_rad_s**2


# ---------------------------------------------------------------- sensors
class GyroCfg(Frozen):
    noise_std_deg_s: NonNeg
    bias_initial_std_deg_s: NonNeg
    bias_walk_deg_s_per_sqrt_s: NonNeg
    nulling_samples: Annotated[int, Field(ge=1, le=10000)]


class HmrCfg(Frozen):
    noise_std_deg: NonNeg


class PressureCfg(Frozen):
    noise_std_m: NonNeg
    alpha: Annotated[float, Field(gt=0, le=1)]
    beta: Annotated[float, Field(gt=0, le=1)]


class DvlCfg(Frozen):
    noise_std_m_s: NonNeg


class SensorsConfig(Frozen):
    gyro: GyroCfg
    hmr3000: HmrCfg
    pressure: PressureCfg
    dvl: DvlCfg


# ---------------------------------------------------------------- controllers
class SlidingGains(Frozen):
    lam: Pos = Field(alias="lambda")
    eta: Pos
    B: Pos


class PiGains(Frozen):
    Kp: NonNeg
    Ki: NonNeg


class AdaptationGains(Frozen):
    M_f: Pos
    M_g: Pos
    eps: Pos
    r1: NonNeg
    r2: NonNeg
    theta_g0: Pos

    @model_validator(mode="after")
    def _consistent(self) -> AdaptationGains:
        if not self.eps <= self.theta_g0:
            raise ValueError(f"eps ({self.eps}) must not exceed theta_g0 ({self.theta_g0})")
        return self


class MembershipSet(Frozen):
    centres: tuple[Finite, ...]
    sigma: Pos

    @field_validator("centres")
    @classmethod
    def _sorted(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if len(v) < 2 or list(v) != sorted(v):
            raise ValueError(f"centres must be at least 2 and increasing, got {list(v)}")
        return v


class PerDofModel(Frozen):
    surge: Any
    heave: Any
    yaw: Any


class ControllersConfig(Frozen):
    control_period_s: Annotated[float, Field(ge=0.005, le=1.0)]
    bumpless_time_constant_s: Pos
    reference_model: dict[str, Pos]
    sliding: dict[Dof, SlidingGains]
    pi: dict[Dof, PiGains]
    adaptation: dict[Dof, AdaptationGains]
    membership: dict[str, MembershipSet]
    rules: dict[str, tuple[str, ...]]

    @model_validator(mode="after")
    def _complete(self) -> ControllersConfig:
        for table in ("sliding", "pi", "adaptation"):
            missing = set(DOFS) - set(getattr(self, table))
            if missing:
                raise ValueError(f"[{table}] lacks {sorted(missing)}")
        for dof in DOFS:
            if f"{dof}_time_constant_s" not in self.reference_model:
                raise ValueError(f"[reference_model] lacks {dof}_time_constant_s")
            for est in ("f", "g"):
                key = f"{dof}_{est}"
                if key not in self.rules:
                    raise ValueError(f"[rules] lacks {key}")
                for s in self.rules[key]:
                    if s not in self.membership:
                        raise ValueError(f"[rules] {key} names membership set '{s}', not in [membership]")
        return self


# ---------------------------------------------------------------- scenarios
Shape = Literal["square", "triangle", "sine", "step", "ramp", "constant"]
# unit suffix -> (kind, SI factor)
UNITS: dict[str, dict[str, tuple[str, float]]] = {
    "surge": {"m_s": ("velocity", 1.0), "m": ("position", 1.0)},
    "heave": {"m": ("position", 1.0), "m_s": ("velocity", 1.0)},
    "yaw": {
        "deg_s": ("velocity", math.pi / 180),
        "deg": ("position", math.pi / 180),
        "rad_s": ("velocity", 1.0),
        "rad": ("position", 1.0),
    },
}


class ReferenceSpec(Frozen):
    """One DOF's reference, in SI (rad, m, rad/s, m/s) after loading."""

    shape: Shape
    kind: Literal["velocity", "position"]
    amplitude: Finite
    offset: Finite
    frequency_hz: NonNeg = 0.0
    start_s: NonNeg = 0.0
    # "propulsion": position reference integrated from a velocity reference saturated to the
    # thrusters' capability (Section 5.3's remedy, hil/reference.py); "none": Table 5's filter only
    velocity_limit: Literal["none", "propulsion"] = "none"


def parse_reference(dof: str, raw: dict[str, Any]) -> ReferenceSpec:
    raw = dict(raw)
    shape = raw.pop("shape", None)
    freq = raw.pop("frequency_hz", 0.0)
    start = raw.pop("start_s", 0.0)
    limit = raw.pop("velocity_limit", "none")
    amp_keys = [k for k in raw if k.startswith("amplitude_")]
    off_keys = [k for k in raw if k.startswith("offset_")]
    if len(amp_keys) != 1:
        raise ValueError(f"needs exactly one amplitude_<unit> key (units {list(UNITS[dof])}), got {amp_keys}")
    unit = amp_keys[0][len("amplitude_") :]
    if unit not in UNITS[dof]:
        raise ValueError(f"unit '{unit}' of {amp_keys[0]} is not one of {list(UNITS[dof])} for {dof}")
    kind, factor = UNITS[dof][unit]
    if limit not in ("none", "propulsion"):
        raise ValueError(f"velocity_limit must be 'none' or 'propulsion', got {limit!r}")
    if limit != "none" and kind != "position":
        raise ValueError(f"velocity_limit applies to position references, not to {amp_keys[0]}")
    off_key = f"offset_{unit}"
    if off_keys and off_keys != [off_key]:
        raise ValueError(f"offset key must be '{off_key}' to match {amp_keys[0]}, got {off_keys}")
    extra = set(raw) - {amp_keys[0], off_key}
    if extra:
        raise ValueError(f"unknown keys {sorted(extra)}")
    return ReferenceSpec(
        shape=shape,
        kind=kind,
        amplitude=float(raw[amp_keys[0]]) * factor,
        offset=float(raw.get(off_key, 0.0)) * factor,
        frequency_hz=freq,
        start_s=start,
        velocity_limit=limit,
    )


class Conditions(Frozen):
    """Test conditions of a scenario, applied on top of whichever truth profile is in use."""

    extra_net_buoyancy_N: Annotated[float, Field(ge=-50, le=50)] = 0.0
    depth_noise_scale: Annotated[float, Field(ge=0, le=20)] = 1.0
    current_m_s: tuple[Finite, Finite, Finite] | None = None


FAULT_NODES = ("thruster_port", "thruster_stbd", "thruster_vfwd", "thruster_vaft", "gyro", "hmr3000", "pressure", "dvl")


class FaultSpec(Frozen):
    """One injected node fault (issue 3; hil/faults.py applies them at control instants).

    `kind` is one of drivers.nodes.FAULT_KINDS; `value` is the kind's parameter (noise std and
    bias in the signal's own unit, delay in s); the fault ends after `duration_s` (None: never)."""

    at_s: Annotated[float, Field(ge=0, allow_inf_nan=False)]
    node: Literal[FAULT_NODES]  # type: ignore[valid-type]
    kind: str
    value: Finite = 0.0
    duration_s: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None

    @model_validator(mode="after")
    def _kind(self) -> FaultSpec:
        from drivers.nodes import FAULT_KINDS

        if self.kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault kind '{self.kind}' (expected one of {', '.join(FAULT_KINDS)})")
        if self.kind.startswith("prop_") and not self.node.startswith("thruster_"):
            raise ValueError(f"fault kind '{self.kind}' is for thruster nodes, got node '{self.node}'")
        if self.kind == "clear" and self.duration_s is not None:
            raise ValueError("fault kind 'clear' takes no duration_s")
        if self.kind in ("noise", "delay") and self.value <= 0:
            raise ValueError(f"fault kind '{self.kind}' needs value > 0, got {self.value}")
        if self.kind in ("corrupt", "corrupt_rx") and not 0.0 <= self.value <= 1.0:
            raise ValueError(
                f"fault kind '{self.kind}' needs value in 0..1 (the fraction of frames that fail; "
                f"0: every frame), got {self.value}"
            )
        return self


class Scenario(Frozen):
    name: str
    description: str = ""
    duration_s: Annotated[float, Field(gt=0, le=36000)]
    adaptation_window_s: Annotated[float, Field(ge=0)] = 0.0
    test_dof: Dof
    plant: str = "tank"
    seed: Annotated[int, Field(ge=0)] = 1
    initial_depth_m: Annotated[float, Field(ge=0.0, le=2.0)] = 1.0
    initial_heading_deg: Finite = 0.0
    reference: dict[Dof, ReferenceSpec]
    conditions: Conditions = Conditions()
    faults: tuple[FaultSpec, ...] = ()

    @field_validator("reference", mode="before")
    @classmethod
    def _refs(cls, v: Any) -> Any:
        out = {}
        for dof, raw in dict(v).items():
            if dof not in DOFS:
                raise ValueError(f"unknown DOF '{dof}' (expected one of {list(DOFS)})")
            if isinstance(raw, dict) and "kind" not in raw:
                try:
                    out[dof] = parse_reference(dof, raw)
                except ValidationError as err:  # name the DOF: key 'reference.<dof>.<field>'
                    e = err.errors()[0]
                    raise ValueError(
                        f"key 'reference.{dof}.{_fmt_loc(e['loc'])}': {e['msg']} (found {e.get('input')!r})"
                    ) from None
            else:
                out[dof] = raw
        return out

    @model_validator(mode="after")
    def _window(self) -> Scenario:
        if self.adaptation_window_s >= self.duration_s:
            raise ValueError("adaptation_window_s must be shorter than duration_s")
        if self.test_dof not in self.reference:
            raise ValueError(f"test_dof '{self.test_dof}' has no [reference.{self.test_dof}]")
        return self

    def reference_for(self, dof: str) -> ReferenceSpec:
        """The DOF's reference; DOFs not under test hold surge 0, yaw rate 0, depth (Section 4.2)."""
        if dof in self.reference:
            return self.reference[dof]
        if dof == "heave":
            return ReferenceSpec(shape="constant", kind="position", amplitude=0.0, offset=self.initial_depth_m)
        return ReferenceSpec(shape="constant", kind="velocity", amplitude=0.0, offset=0.0)


class CanErrorRule(Frozen):
    """configs/can_errors.toml: when reported bus-offs make a node fault, and when it ends."""

    bus_off_count: Annotated[int, Field(ge=1, le=1000)]
    bus_off_window_s: Annotated[float, Field(gt=0, le=3600, allow_inf_nan=False)]
    quiet_s: Annotated[float, Field(gt=0, le=3600, allow_inf_nan=False)]


# ---------------------------------------------------------------- loading
M = TypeVar("M", bound=BaseModel)


def _fmt_loc(loc: tuple[Any, ...]) -> str:
    return ".".join(str(p) for p in loc) or "(top level)"


def load_model(path: Path, model: type[M], data: dict[str, Any] | None = None) -> M:
    """Parse `path` as TOML and validate it as `model`; errors name file, key, problem and value."""
    path = Path(path)
    if data is None:
        try:
            data = tomllib.loads(path.read_text())
        except FileNotFoundError as err:
            raise ConfigError(f"{path}: file not found") from err
        except tomllib.TOMLDecodeError as err:
            raise ConfigError(f"{path}: not valid TOML: {err}") from err
    try:
        return model.model_validate(data)
    except ValidationError as err:
        e = err.errors()[0]
        found = e.get("input")
        found_s = "" if isinstance(found, dict) else f" (found {found!r})"
        more = f" (+{len(err.errors()) - 1} more)" if len(err.errors()) > 1 else ""
        if e["msg"].startswith("Value error, key '"):  # a nested validator already named the full key
            raise ConfigError(f"{path}: {e['msg'][len('Value error, ') :]}{more}") from err
        raise ConfigError(f"{path}: key '{_fmt_loc(e['loc'])}': {e['msg']}{found_s}{more}") from err


def resolve(kind: str, name_or_path: str) -> Path:
    """A config by name from configs/<kind>/ or a path to a TOML file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.exists():
            raise ConfigError(f"{p}: file not found")
        return p
    cand = CONFIG_DIR / kind / f"{name_or_path}.toml"
    if not cand.exists():
        names = sorted(q.stem for q in (CONFIG_DIR / kind).glob("*.toml"))
        raise ConfigError(f"no {kind[:-1]} named '{name_or_path}' (known: {', '.join(names)}; or give a .toml path)")
    return cand


def load_vehicle(path: Path | None = None) -> VehicleConfig:
    return load_model(path or CONFIG_DIR / "vehicle.toml", VehicleConfig)


def load_thrusters(path: Path | None = None) -> ThrustersConfig:
    return load_model(path or CONFIG_DIR / "thrusters.toml", ThrustersConfig)


def load_sensors(path: Path | None = None) -> SensorsConfig:
    return load_model(path or CONFIG_DIR / "sensors.toml", SensorsConfig)


def load_controllers(path: Path | None = None) -> ControllersConfig:
    return load_model(path or CONFIG_DIR / "controllers.toml", ControllersConfig)


def load_can_errors(path: Path | None = None) -> CanErrorRule:
    return load_model(path or CONFIG_DIR / "can_errors.toml", CanErrorRule)


def load_plant(name_or_path: str = "tank") -> TruthProfile:
    return load_model(resolve("plants", name_or_path), TruthProfile)


def load_scenario(name_or_path: str) -> Scenario:
    return load_model(resolve("scenarios", name_or_path), Scenario)


def scenario_copy(base: str, duration_s: float, directory: Path, name: str, adaptation_window_s: float) -> Path:
    """A copy of scenario ``base`` as ``directory/<name>.toml`` with another duration and
    adaptation window (for processes that load the scenario by path: perf, soak)."""
    lines = []
    for line in resolve("scenarios", base).read_text().splitlines():
        key = line.split("=", 1)[0].strip()
        if key == "duration_s":
            line = f"duration_s = {duration_s}"
        elif key == "adaptation_window_s":
            line = f"adaptation_window_s = {adaptation_window_s}"
        elif key == "name":
            line = f'name = "{name}"'
        lines.append(line)
    path = directory / f"{name}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def scenario_names() -> list[str]:
    return sorted(p.stem for p in (CONFIG_DIR / "scenarios").glob("*.toml"))
