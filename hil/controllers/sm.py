"""Model-based sliding-mode controller, eq. 7, with the nominal model of Table 3:

s = de + lambda e
tau = g_hat^-1 ( -f_hat + a_d - lambda de - eta_D sat(B s) )      # eq. 7 (-f_hat: paper-notes)
"""

from __future__ import annotations

from hil.config import Dof
from hil.controllers.base import DofController, DofOutput, DofSample, sat
from hil.controllers.context import ControllerContext
from hil.nominal import nominal_dof


class SlidingModeController(DofController):
    name = "sm"

    def __init__(self, dof: Dof, ctx: ControllerContext):
        sg = ctx.cfg.sliding[dof]
        self.lam, self.eta, self.B = sg.lam, sg.eta, sg.B
        self.model = nominal_dof(ctx.nominal, dof)

    def update(self, x: DofSample) -> DofOutput:
        return self.step(x.e, x.de, x.a_d, x.xi, x.tau_max_si, x.dt_s)

    def step(self, e, de, a_d, xi, tau_max_si, dt_s) -> DofOutput:
        s = de + self.lam * e
        f_hat, g_hat = self.model.f(xi), self.model.g
        tau = (-f_hat + a_d - self.lam * de - self.eta * sat(self.B * s)) / g_hat  # eq. 7
        return DofOutput(tau, s, f_hat, g_hat)
