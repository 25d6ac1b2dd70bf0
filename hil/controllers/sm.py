"""Model-based sliding-mode controller, eq. 7, with the nominal model of Table 3:

    s = de + lambda e
    tau = g_hat^-1 ( -f_hat + a_d - lambda de - eta_D sat(B s) )      # eq. 7 (-f_hat: paper-notes)
"""
from __future__ import annotations

from hil.controllers.base import DofController, DofOutput, DofSample, sat
from hil.controllers.context import ControllerContext
from hil.nominal import nominal_dof


class SlidingModeController(DofController):
    name = "sm"

    def __init__(self, dof: str, ctx: ControllerContext):
        sg = ctx.cfg.sliding[dof]
        self.lam, self.eta, self.B = sg.lam, sg.eta, sg.B
        self.model = nominal_dof(ctx.nominal, dof)

    def update(self, x: DofSample) -> DofOutput:
        s = x.de + self.lam * x.e
        f_hat, g_hat = self.model.f(x.xi), self.model.g
        tau = (-f_hat + x.a_d - self.lam * x.de - self.eta * sat(self.B * s)) / g_hat   # eq. 7
        return DofOutput(tau=tau, s=s, f_hat=f_hat, g_hat=g_hat)
