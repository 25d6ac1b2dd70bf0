"""One DOF of the vehicle's kinematic controller: reference model, controllers, bumpless switch.

Controllers are kept per name for the whole run, so an AFSM's estimator survives being switched
away and back. Bumpless transfer (Astrom & Hagglund, "Advanced PID Control", 2006, sec. 3.5):
at a switch the difference between the old and the new law's demand is carried as an offset
that decays with `bumpless_time_constant_s`, so the thrust demand is continuous.
"""

from __future__ import annotations

import math

from hil.angles import wrap_angle
from hil.config import ReferenceSpec
from hil.controllers import DofOutput, make
from hil.controllers.base import DofController
from hil.controllers.context import ControllerContext
from hil.nominal import nominal_dof
from hil.reference import ReferenceGenerator, ReferencePoint


class DofChannel:
    def __init__(
        self,
        dof: str,
        ctx: ControllerContext,
        controller: str,
        spec: ReferenceSpec,
        initial_position: float,
        angular: bool,
    ):
        self.dof = dof
        self.ctx = ctx
        self.dt = ctx.cfg.control_period_s
        self.angular = angular
        self.controllers: dict[str, DofController] = {}
        self.active = controller
        self._ctrl = self._get(controller)  # the active law (self.controllers[self.active])
        self.reference = ReferenceGenerator(
            spec,
            ctx.cfg.reference_model[f"{dof}_time_constant_s"],
            self.dt,
            initial_position,
            nominal_dof(ctx.nominal, dof),
        )
        self.bump_offset_si = 0.0
        self._bump_decay = math.exp(-self.dt / ctx.cfg.bumpless_time_constant_s)
        self._pending_switch: str | None = None
        self.last_tau_si = 0.0
        self.last_output = DofOutput(tau=0.0)
        self.last_ref = ReferencePoint(initial_position, 0.0, 0.0, initial_position)

    def _get(self, name: str) -> DofController:
        if name not in self.controllers:
            self.controllers[name] = make(name, self.dof, ctx=self.ctx)
        return self.controllers[name]

    def select(self, name: str) -> None:
        """Switch law at the next control instant (validated here: unknown names raise)."""
        self._get(name)
        self._pending_switch = name

    def set_reference(self, spec: ReferenceSpec) -> None:
        self.reference.replace(spec)

    @property
    def position_from_heading(self) -> bool:
        return self.angular and self.reference.is_position

    def update(
        self, t_s: float, position: float, velocity: float, xi: tuple[float, float, float, float], tau_max_si: float
    ) -> tuple[float, DofOutput, ReferencePoint]:
        """Demand (N or N m, before allocation limits) at control instant t_s."""
        reference = self.reference
        ref = reference.step(t_s, tau_max_si)
        e = position - ref.x_d
        if self.angular and reference.is_position:  # position_from_heading
            e = wrap_angle(e)
        de = velocity - ref.v_d
        pending = self._pending_switch
        if pending is not None and pending != self.active:
            new = self.controllers[pending]
            new.on_activate()
            self.active, self._ctrl = pending, new
            out = new.step(e, de, ref.a_d, xi, tau_max_si, self.dt)
            self.bump_offset_si = self.last_tau_si - out.tau * new.si_per_unit
        else:
            out = self._ctrl.step(e, de, ref.a_d, xi, tau_max_si, self.dt)
            self.bump_offset_si *= self._bump_decay
        self._pending_switch = None
        tau_si = out.tau * self._ctrl.si_per_unit + self.bump_offset_si
        self.last_tau_si = tau_si
        self.last_output = out
        self.last_ref = ref
        return tau_si, out, ref
