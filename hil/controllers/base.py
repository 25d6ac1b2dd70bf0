"""Per-DOF kinematic controller interface and registry: an ABC and a name -> (module, class) table imported
lazily, so PI / SM / AFSM per DOF is a config value, never a code edit.

A controller maps one DOF's errors to a generalised force. Convention (Section 3):
    e = x - x_d,  de = v - v_d,  s = de + lambda e            (sliding surface)
Units: surge and heave N; yaw N m, except where a law works in the differential thruster
force (AFSM yaw, Table 9), which it declares with `si_per_unit` (the lever arm).
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from collections.abc import Iterator, Mapping
from dataclasses import dataclass

REGISTRY: dict[str, tuple[str, str]] = {
    "pi": ("hil.controllers.pi", "PiController"),
    "sm": ("hil.controllers.sm", "SlidingModeController"),
    "afsm": ("hil.controllers.afsm", "AfsmController"),
    "afsm-aw": ("hil.controllers.afsm_aw", "AfsmAwController"),
}
NAMES = tuple(REGISTRY)


@dataclass(frozen=True, slots=True)
class DofSample:
    """What one DOF's controller sees at a control instant (SI, body frame)."""

    e: float  # position error x - x_d (m or rad, wrapped for angles)
    de: float  # velocity error v - v_d (m/s or rad/s)
    a_d: float  # reference acceleration (m/s^2 or rad/s^2)
    xi: tuple[float, float, float, float]  # fuzzy inputs (u, v, w m/s, r rad/s)
    tau_max_si: float  # largest |tau| (N or N m) the thrusters can give this DOF now
    dt_s: float


class _NoExtra(Mapping):
    """The empty, read-only `DofOutput.extra` of laws with no extra outputs: one shared object,
    so building an output at every control period allocates no dict."""

    __slots__ = ()
    __hash__ = object.__hash__  # hashable, so a dataclass may take it as a default

    def __getitem__(self, key: str) -> float:
        raise KeyError(key)

    def __iter__(self) -> Iterator[str]:
        return iter(())

    def __len__(self) -> int:
        return 0


NO_EXTRA: Mapping[str, float] = _NoExtra()


@dataclass(slots=True)
class DofOutput:
    tau: float  # demand in the controller's own unit (see si_per_unit)
    s: float = 0.0  # sliding surface
    f_hat: float = 0.0  # estimate of f (m/s^2 or rad/s^2)
    g_hat: float = 0.0  # estimate of g (1/kg, 1/(kg m^2), or m/(kg m^2) for AFSM yaw)
    theta_f_norm: float = 0.0
    theta_g_norm: float = 0.0
    extra: Mapping[str, float] = NO_EXTRA  # law-specific values (afsm-aw: its hedge states)


class DofController(ABC):
    name: str = ""
    si_per_unit: float = 1.0  # multiply `tau` by this to get N or N m

    @abstractmethod
    def update(self, x: DofSample) -> DofOutput:
        """Compute the demand at this instant and advance any internal state by dt."""

    def step(
        self, e: float, de: float, a_d: float, xi: tuple[float, float, float, float], tau_max_si: float, dt_s: float
    ) -> DofOutput:
        """update() on a DofSample of these fields. The per-control-period call (DofChannel):
        a law may override it to skip building the sample; update() must then give the same."""
        return self.update(DofSample(e=e, de=de, a_d=a_d, xi=xi, tau_max_si=tau_max_si, dt_s=dt_s))

    def on_activate(self) -> None:  # noqa: B027 -- a hook with a default of doing nothing, not abstract
        """Called when this controller takes over the DOF (bumpless transfer keeps estimators)."""


def sat(x: float) -> float:
    """Saturation function sat(.) of eq. 7 (boundary layer)."""
    return 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)


def make(name: str, dof: str, **kw) -> DofController:
    if name not in REGISTRY:
        raise ValueError(f"unknown controller '{name}' (expected one of {', '.join(NAMES)})")
    mod, cls = REGISTRY[name]
    return getattr(importlib.import_module(mod), cls)(dof=dof, **kw)
