"""Reference shapes (Table 10) and the reference model of Table 5.

Reference model: first-order Butterworth low-pass, discretised with Euler at the control
period as the paper integrates (Section 3 notes):  y_k = y_{k-1} + (dt / T) (r_k - y_{k-1}).
Position references: the filter gives x_d; backward differences give v_d and a_d.
Velocity references: the filter gives v_d, a backward difference a_d, and x_d is the Euler
integral of v_d (Section 5.1).

Saturated position references (`velocity_limit = "propulsion"`, Section 5.3's remedy: "obtain
the position references from the integration of velocity references, which could be saturated
to reasonable values for the propulsion system"): the filter's output y is followed by x_d, the
Euler integral of a velocity reference v_d held within what the DOF's thrusters can give on the
nominal model (Table 3), from the DOF's thrust capacity F (N or N m, both thrusters at their
limit, as the allocation hands it each period):
    v_max = sqrt(F / X)     terminal speed at full thrust against the square drag X
    a_max = F / m           acceleration from rest at full thrust, m = mass incl. added mass
v_d moves towards the speed that reaches y within a step, never faster than v_max nor than the
speed from which a_max can still stop at y (sqrt(2 a_max |y - x_d|)), and changes by at most
a_max dt per step. Nothing here is tuned: F, X and m are the configs' thruster limits and Table 3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hil.config import ReferenceSpec
from hil.nominal import NominalDof


def shape_value(spec: ReferenceSpec, t_s: float) -> float:
    """Raw (unfiltered) reference at time t (SI)."""
    t = t_s - spec.start_s
    a, off, f = spec.amplitude, spec.offset, spec.frequency_hz
    if spec.shape == "constant" or t < 0.0:
        return off
    if spec.shape == "step":
        return off + a
    if spec.shape == "ramp":
        return off + a * t  # amplitude per second
    phase = math.fmod(f * t, 1.0)
    if spec.shape == "square":
        return off + (a if phase < 0.5 else -a)
    if spec.shape == "triangle":  # starts at offset rising, peaks +a at 1/4 period
        tri = 4.0 * phase if phase < 0.25 else (2.0 - 4.0 * phase if phase < 0.75 else 4.0 * phase - 4.0)
        return off + a * tri
    if spec.shape == "sine":
        return off + a * math.sin(2.0 * math.pi * phase)
    raise ValueError(f"unknown reference shape '{spec.shape}'")


@dataclass(slots=True)
class ReferencePoint:
    x_d: float
    v_d: float
    a_d: float
    raw: float


def shape_function(spec: ReferenceSpec):
    """t_s -> shape_value(spec, t_s), with the shape's branch chosen once (same arithmetic)."""
    start, a, off, f = spec.start_s, spec.amplitude, spec.offset, spec.frequency_hz
    shape = spec.shape
    fmod = math.fmod
    if shape == "constant":
        return lambda t_s: off
    if shape == "square":

        def square(t_s: float) -> float:
            t = t_s - start
            if t < 0.0:
                return off
            return off + (a if fmod(f * t, 1.0) < 0.5 else -a)

        return square
    if shape == "triangle":

        def triangle(t_s: float) -> float:
            t = t_s - start
            if t < 0.0:
                return off
            phase = fmod(f * t, 1.0)
            tri = 4.0 * phase if phase < 0.25 else (2.0 - 4.0 * phase if phase < 0.75 else 4.0 * phase - 4.0)
            return off + a * tri

        return triangle
    return lambda t_s: shape_value(spec, t_s)


class ReferenceGenerator:
    """One DOF's reference model state (Table 5). Call `step(t)` once per control period."""

    def __init__(
        self,
        spec: ReferenceSpec,
        time_constant_s: float,
        dt_s: float,
        initial_position: float,
        nominal: NominalDof | None = None,
    ):
        self.nominal = nominal
        self.spec = spec
        self.alpha = min(dt_s / time_constant_s, 1.0)
        self.dt = dt_s
        self.x_d = initial_position
        self.v_d = 0.0
        self.a_d = 0.0
        self._y = initial_position if spec.kind == "position" else 0.0
        self._started = False

    @property
    def spec(self) -> ReferenceSpec:
        return self._spec

    @spec.setter
    def spec(self, spec: ReferenceSpec) -> None:
        self._spec = spec
        self.is_position = spec.kind == "position"
        self.is_saturated = spec.velocity_limit == "propulsion"
        if self.is_saturated and self.nominal is None:
            raise ValueError("velocity_limit = 'propulsion' needs the DOF's nominal model (mass, drag)")
        self._shape = shape_function(spec)

    def replace(self, spec: ReferenceSpec) -> None:
        """New shape from now on; filter states carried over (no step in x_d)."""
        if spec.kind != self.spec.kind:
            self._y = self.x_d if spec.kind == "position" else self.v_d
        self.spec = spec

    def hold_at(self, position: float) -> ReferencePoint:
        """Restart the reference model at rest at ``position`` (the vehicle while disarmed:
        nothing integrates, the next step filters from here towards the shape)."""
        self.x_d, self.v_d, self.a_d = position, 0.0, 0.0
        self._y = position if self.is_position else 0.0
        return ReferencePoint(position, 0.0, 0.0, position)

    def saturation_limits(self, force_max_si: float) -> tuple[float, float]:
        """(v_max, a_max) of the saturated position reference for a thrust capacity F (module doc)."""
        n = self.nominal
        assert n is not None, "checked when the spec was set"
        return math.sqrt(force_max_si / n.drag), force_max_si / n.mass

    def step(self, t_s: float, force_max_si: float | None = None) -> ReferencePoint:
        """The reference at control instant t_s; force_max_si: the DOF's thrust capacity (N or
        N m) this period, used by saturated position references only."""
        r = self._shape(t_s)
        if not self._started:
            self._started = True
            if not self.is_position:
                self._y = 0.0
        y_prev = self._y
        y = self._y = y_prev + self.alpha * (r - y_prev)
        dt = self.dt
        if self.is_saturated:
            return self._saturated_step(y, r, force_max_si)
        if self.is_position:
            v_new = (y - self.x_d) / dt  # backward difference
            self.a_d = a_d = (v_new - self.v_d) / dt
            self.v_d = v_new
            self.x_d = y
            return ReferencePoint(y, v_new, a_d, r)
        self.a_d = a_d = (y - self.v_d) / dt
        self.v_d = y
        self.x_d = x_d = self.x_d + dt * y  # Euler integral (Section 5.1)
        return ReferencePoint(x_d, y, a_d, r)

    def _saturated_step(self, y: float, r: float, force_max_si: float | None) -> ReferencePoint:
        if force_max_si is None or force_max_si <= 0.0:
            raise ValueError(f"a saturated reference needs the DOF's thrust capacity > 0, got {force_max_si}")
        dt = self.dt
        v_max, a_max = self.saturation_limits(force_max_si)
        e = y - self.x_d
        speed = min(abs(e) / dt, math.sqrt(2.0 * a_max * abs(e)), v_max)
        v_want = math.copysign(speed, e)
        dv = min(max(v_want - self.v_d, -a_max * dt), a_max * dt)
        self.a_d = a_d = dv / dt
        self.v_d = v = self.v_d + dv
        self.x_d = x_d = self.x_d + dt * v  # Euler integral of the saturated v_d
        return ReferencePoint(x_d, v, a_d, r)
