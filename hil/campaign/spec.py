"""A campaign file (configs/campaigns/*.toml), validated into a frozen Campaign and expanded into
cases. Every key is documented in docs/campaigns.md; a bad file raises ConfigError naming the
file, the key, the allowed range and the value found (hil.config.load_model).

Sampled truth profiles draw, per profile, each sampled key in the order of SAMPLE_KEYS (a per-DOF
range draws surge, sway, heave, yaw in that order) with random.Random(sampler seed), rounded to 4
decimals: the same file gives the same profiles on every machine.
"""

from __future__ import annotations

import random
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError, field_validator, model_validator

from hil import config as C
from hil.errors import ConfigError

CAMPAIGN_DIR = C.CONFIG_DIR / "campaigns"
PER_DOF = ("surge", "sway", "heave", "yaw")
TIMEOUT_BASE_S = 60.0
# truth-profile keys that may be sampled; the first two take one range or one per DOF
SAMPLE_KEYS = (
    "added_mass_scale",
    "drag_scale",
    "thrust_coefficient_scale",
    "advance_speed_loss",
    "tether_drag_N_per_m_s",
    "net_buoyancy_N",
)
METRICS = (
    "position_error",
    "velocity_error",
    "effort",
    "saturated_fraction",
    "position_error_rms",
    "velocity_error_rms",
)
Finite = C.Finite
Range = tuple[Finite, Finite]


class SeedRange(C.Frozen):
    from_: Annotated[int, Field(ge=0, alias="from")]
    count: Annotated[int, Field(ge=1, le=100_000)]


class Sample(C.Frozen):
    """[sample]: n truth profiles drawn uniformly inside `range`, the other keys from `base`."""

    n: Annotated[int, Field(ge=1, le=100_000)]
    seed: Annotated[int, Field(ge=0)] = 0
    base: str = "nominal"
    range: dict[str, Range | dict[str, Range]]

    @field_validator("range")
    @classmethod
    def _ranges(cls, v: dict[str, Any]) -> dict[str, Any]:
        for key, r in v.items():
            if key not in SAMPLE_KEYS:
                raise ValueError(
                    f"key 'sample.range.{key}': not a sampled truth key (expected one of {', '.join(SAMPLE_KEYS)})"
                )
            per = r if isinstance(r, dict) else {"": r}
            if isinstance(r, dict):
                if key not in ("added_mass_scale", "drag_scale"):
                    raise ValueError(
                        f"key 'sample.range.{key}': only added_mass_scale and drag_scale take a range per DOF"
                    )
                bad = set(r) - set(PER_DOF)
                if bad:
                    raise ValueError(
                        f"key 'sample.range.{key}': unknown DOF {sorted(bad)} (expected {', '.join(PER_DOF)})"
                    )
            for dof, (lo, hi) in per.items():
                name = f"{key}.{dof}" if dof else key
                if not lo <= hi:
                    raise ValueError(f"key 'sample.range.{name}': expected low <= high, found [{lo}, {hi}]")
                for end in (lo, hi):  # both ends must be valid truth values (hil.config.TruthProfile)
                    try:
                        C.TruthProfile.model_validate({key: {dof: end} if dof else end})
                    except ValidationError as err:
                        raise ValueError(
                            f"key 'sample.range.{name}': {end} is outside the truth profile's range: "
                            f"{err.errors()[0]['msg']}"
                        ) from None
        return v


class Check(C.Frozen):
    """[[check]]: a per-case bound on one metric, e.g. metric = "yaw.position_error", max = 0.1."""

    metric: str
    max: Finite | None = None
    min: Finite | None = None
    scenario: str | None = None
    controller: str | None = None

    @model_validator(mode="after")
    def _bound(self) -> Check:
        dof, _, m = self.metric.partition(".")
        if dof not in C.DOFS or m not in METRICS:
            raise ValueError(
                f"key 'check.metric': expected DOF.METRIC with DOF in {', '.join(C.DOFS)} and METRIC in "
                f"{', '.join(METRICS)}, found {self.metric!r}"
            )
        if self.max is None and self.min is None:
            raise ValueError(f"key 'check': {self.metric} needs max or min (or both)")
        return self

    def applies(self, case: Case) -> bool:
        return (self.scenario is None or self.scenario == case.scenario) and (
            self.controller is None or self.controller == case.controller
        )

    @property
    def name(self) -> str:
        bounds = [f">= {self.min:g}"] if self.min is not None else []
        bounds += [f"<= {self.max:g}"] if self.max is not None else []
        return f"{self.metric} {' and '.join(bounds)}"


class CampaignFile(C.Frozen):
    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9._-]+$")]
    description: str = ""
    scenarios: Annotated[tuple[str, ...], Field(min_length=1)]
    controllers: Annotated[tuple[str, ...], Field(min_length=1)]
    seeds: tuple[int, ...] | SeedRange | None = None
    plants: Annotated[tuple[str, ...], Field(min_length=1)] | None = None
    sample: Sample | None = None
    transport: Literal["inproc", "lockstep"] = "inproc"
    # per run; default: TIMEOUT_BASE_S + the scenario's duration_s (a bench run is faster than
    # real time, so one slower than that plus a minute of start-up is hung)
    timeout_s: Annotated[float, Field(gt=0, le=86400)] | None = None
    check: tuple[Check, ...] = ()
    findings: Literal["paper"] | None = None
    findings_checked: bool = True

    @field_validator("seeds", mode="before")
    @classmethod
    def _seeds(cls, v: Any) -> Any:
        """A list of seeds >= 0, or {from, count}."""
        if isinstance(v, dict):
            try:
                return SeedRange.model_validate(v)
            except ValidationError as err:
                e = err.errors()[0]
                raise ValueError(
                    f"key 'seeds.{'.'.join(map(str, e['loc']))}': {e['msg']} (found {e.get('input')!r})"
                ) from None
        if not isinstance(v, (list, tuple)) or not v:
            raise ValueError(f"key 'seeds': expected a non-empty list of seeds or {{from, count}}, found {v!r}")
        for x in v:
            if not isinstance(x, int) or isinstance(x, bool) or x < 0:
                raise ValueError(f"key 'seeds': expected integers >= 0, found {x!r}")
        return tuple(v)

    @model_validator(mode="after")
    def _plants(self) -> CampaignFile:
        if self.plants is not None and self.sample is not None:
            raise ValueError("key 'plants': give plants or [sample], not both (sampled profiles are the plants)")
        return self


@dataclass(frozen=True)
class Case:
    """One run: the keys a results row starts with. `plant` is a name/path or a sampled profile's
    name; `profile` the sampled profile's values (None for a named plant)."""

    scenario: str
    controller: str
    plant: str
    seed: int | None
    transport: str
    profile: dict | None = field(default=None, compare=False, hash=False)
    deviations: tuple[tuple[str, float], ...] = ()
    scenario_file: str | None = None  # the scenario resolved next to the campaign file, if a path
    plant_file: str | None = None
    timeout_s: float | None = field(default=None, compare=False)  # None: TIMEOUT_BASE_S + duration_s
    series: bool = field(default=False, compare=False)  # inproc: the row also carries hil.plots.series_of

    @property
    def scenario_ref(self) -> str:
        return self.scenario_file or self.scenario

    @property
    def plant_ref(self) -> str:
        return self.plant_file or self.plant

    @property
    def case_id(self) -> str:
        seed = "scenario" if self.seed is None else self.seed
        return f"{self.scenario}|{self.controller}|{self.plant}|{seed}|{self.transport}"

    def controllers(self, test_dof: str) -> dict[str, str]:
        """A bare name goes on the scenario's test DOF (others PI); a spec `yaw=afsm,...` as `run`."""
        from hil.runner import parse_controllers

        if "=" in self.controller:
            return parse_controllers(self.controller)
        out = parse_controllers(None)
        out[test_dof] = parse_controllers(self.controller)[test_dof]
        return out


@dataclass(frozen=True)
class Campaign:
    spec: CampaignFile
    path: Path | None
    cases: tuple[Case, ...]

    @property
    def name(self) -> str:
        return self.spec.name

    def checks_for(self, case: Case) -> list[Check]:
        return [c for c in self.spec.check if c.applies(case)]


def _scenario_ref(ref: str, base: Path | None) -> str:
    """A scenario/plant path relative to the campaign file (absolute), else the name as given."""
    if base is not None and ref.endswith(".toml") and not Path(ref).is_absolute():
        cand = base / ref
        if cand.exists():
            return str(cand.resolve())
    return ref


def sample_profiles(sample: Sample, where: str) -> list[tuple[C.TruthProfile, tuple[tuple[str, float], ...]]]:
    """The n profiles of [sample] and, for each, the sampled deviations as (column, value)."""
    base = C.load_plant(sample.base).model_dump()
    rng = random.Random(sample.seed)
    out = []
    for i in range(sample.n):
        vals = dict(base)
        devs: list[tuple[str, float]] = []
        for key in SAMPLE_KEYS:
            if key not in sample.range:
                continue
            r = sample.range[key]
            if isinstance(r, dict):
                per = dict(base[key])
                for dof in PER_DOF:
                    if dof in r:
                        per[dof] = round(rng.uniform(*r[dof]), 4)
                        devs.append((f"{key}.{dof}", per[dof]))
                vals[key] = per
            else:
                vals[key] = round(rng.uniform(*r), 4)
                devs.append((key, vals[key]))
        vals["name"] = f"{where}-s{sample.seed}-{i}"
        vals["description"] = f"sampled profile {i} of campaign {where} (sampler seed {sample.seed})"
        out.append((C.TruthProfile.model_validate(vals), tuple(devs)))
    return out


def seeds_of(spec: CampaignFile) -> list[int | None]:
    if spec.seeds is None:
        return [None]
    if isinstance(spec.seeds, SeedRange):
        return list(range(spec.seeds.from_, spec.seeds.from_ + spec.seeds.count))
    return list(spec.seeds)


def expand(spec: CampaignFile, path: Path | None = None) -> Campaign:
    """All cases, in a fixed order: plant, seed, scenario, controller."""
    where = str(path) if path else f"campaign {spec.name}"
    base = path.parent if path else None
    try:
        scenarios = [(s, _scenario_ref(s, base), C.load_scenario(_scenario_ref(s, base))) for s in spec.scenarios]
        for ctl in spec.controllers:
            for _, _, sc in scenarios:
                Case(sc.name, ctl, "", None, spec.transport).controllers(sc.test_dof)
        if spec.sample is not None:
            plants = [(p.name, p.model_dump(mode="json"), devs) for p, devs in sample_profiles(spec.sample, spec.name)]
        else:
            plants = []
            for ref in spec.plants or ("__scenario__",):
                if ref != "__scenario__":
                    C.load_plant(_scenario_ref(ref, base))
                plants.append((ref, None, ()))
    except ConfigError as err:
        raise ConfigError(f"{where}: {err}") from err
    cases = []
    for plant, profile, devs in plants:
        for seed in seeds_of(spec):
            for ref, file, sc in scenarios:
                for ctl in spec.controllers:
                    pname = sc.plant if plant == "__scenario__" else plant
                    pfile = _scenario_ref(pname, base) if profile is None else None
                    cases.append(
                        Case(
                            ref,
                            ctl,
                            pname,
                            seed,
                            spec.transport,
                            profile,
                            devs,
                            file if file != ref else None,
                            pfile if pfile != pname else None,
                            spec.timeout_s if spec.timeout_s is not None else TIMEOUT_BASE_S + sc.duration_s,
                        )
                    )
    ids = [c.case_id for c in cases]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise ConfigError(f"{where}: case {dup} appears twice (a scenario, controller, plant or seed is listed twice)")
    return Campaign(spec, path, tuple(cases))


def resolve_campaign(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.exists():
            raise ConfigError(f"{p}: file not found")
        return p
    cand = CAMPAIGN_DIR / f"{name_or_path}.toml"
    if not cand.exists():
        names = sorted(q.stem for q in CAMPAIGN_DIR.glob("*.toml"))
        raise ConfigError(f"no campaign named '{name_or_path}' (known: {', '.join(names)}; or give a .toml path)")
    return cand


def load_campaign(name_or_path: str) -> Campaign:
    path = resolve_campaign(name_or_path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML: {err}") from err
    spec = C.load_model(path, CampaignFile, data)
    return expand(spec, path)
