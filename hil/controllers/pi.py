"""Velocity PI controller, eq. 4: tau = -(K_p de + K_i e) (Table 6 gains, which eq. 16 reproduces).

With velocity references, e is the integral of the velocity error (Section 5.1), so the
"integral" lives in the DOF's position estimate, not in this stateless law.
"""
from __future__ import annotations

from hil.controllers.base import DofController, DofOutput, DofSample
from hil.controllers.context import ControllerContext
from hil.nominal import nominal_dof


class PiController(DofController):
    name = "pi"

    def __init__(self, dof: str, ctx: ControllerContext):
        g = ctx.cfg.pi[dof]
        self.kp, self.ki = g.Kp, g.Ki
        self.g_nominal = nominal_dof(ctx.nominal, dof).g

    def update(self, x: DofSample) -> DofOutput:
        tau = -(self.kp * x.de + self.ki * x.e)   # eq. 4 with e = x - x_d
        return DofOutput(tau=tau, g_hat=self.g_nominal)
