"""Velocity PI controller, eq. 4: tau = -(K_p de + K_i e) (Table 6 gains, which eq. 16 reproduces).

With velocity references, e is the integral of the velocity error (Section 5.1), so the
"integral" lives in the DOF's position estimate, not in this stateless law.
"""

from __future__ import annotations

from hil.config import Dof
from hil.controllers.base import DofController, DofOutput, DofSample
from hil.controllers.context import ControllerContext
from hil.nominal import nominal_dof


class PiController(DofController):
    name = "pi"

    def __init__(self, dof: Dof, ctx: ControllerContext):
        g = ctx.cfg.pi[dof]
        self.kp, self.ki = g.Kp, g.Ki
        self.g_nominal = nominal_dof(ctx.nominal, dof).g

    def update(self, x: DofSample) -> DofOutput:
        return self.step(x.e, x.de, x.a_d, x.xi, x.tau_max_si, x.dt_s)

    def step(self, e, de, a_d, xi, tau_max_si, dt_s) -> DofOutput:
        tau = -(self.kp * de + self.ki * e)  # eq. 4 with e = x - x_d
        return DofOutput(tau, 0.0, 0.0, self.g_nominal)
