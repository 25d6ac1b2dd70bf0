"""AFSM with anti-windup for thruster saturation (`afsm-aw`): the problem Section 5.2 leaves open.

Based on pseudo-control hedging (E. N. Johnson and A. J. Calise, "Limited authority adaptive
flight control for reusable launch vehicles", J. Guid. Control Dyn. 26(6), 2003) and the
compensated tracking errors of command-filtered adaptive control (J. A. Farrell, M. Polycarpou,
M. Sharma, W. Dong, "Command filtered backstepping", IEEE TAC 54(6), 2009):

1. The demand is limited to what the thrusters can give this DOF now (tau_max, known to the
   vehicle: same limits as every controller), tau_sat = sat(tau).
2. Hedging: the part of the demanded acceleration the thrusters cannot deliver,
   nu_h = g_hat (tau_sat - tau), is taken out of the reference the controller tracks. A hedge
   offset (delta_x, delta_v) on the reference obeys
       delta_v' = nu_h - 2 k delta_v - k^2 delta_x,   delta_x' = delta_v,   k = eta_D B
   (critically damped return at the boundary-layer rate eta_D B of Table 6, so no new constant),
   and the controller tracks x_d + delta_x, v_d + delta_v with feedforward a_d - 2 k delta_v - k^2 delta_x.
   The hedge term nu_h itself is not fed forward: with it, the discrete loop tau_k -> nu_h ->
   tau_{k+1} has an eigenvalue of -1 and the demand chatters bang-bang between the limits
   (the algebraic loop of PCH, here resolved by leaving nu_h to the states).
3. Adaptation (eq. 12a-c) runs on the sliding surface of the hedged errors and with the applied
   (saturated) tau, so saturation does not drive theta_f and theta_g.
Same constants as `afsm` (Tables 5-9); no knowledge of the scenario.
"""

from __future__ import annotations

import math

from hil.config import Dof
from hil.controllers.afsm import AfsmController
from hil.controllers.base import DofOutput, DofSample, sat
from hil.kernel.afsm_law import afsm_aw_step


class AfsmAwController(AfsmController):
    name = "afsm-aw"

    def __init__(self, dof: Dof, ctx):
        super().__init__(dof, ctx)
        self.k_hedge = self.eta * self.B
        self.delta_x = 0.0
        self.delta_v = 0.0

    def on_activate(self) -> None:
        self.delta_x = self.delta_v = 0.0

    def _hedged(self, e: float, de: float, a_d: float) -> tuple[float, float, float, float]:
        """Errors against the hedged reference (x_d + delta_x, v_d + delta_v), its feedforward
        a_d + pull, and pull = -2 k delta_v - k^2 delta_x (module docstring, 2.)."""
        k = self.k_hedge
        pull = -2.0 * k * self.delta_v - k * k * self.delta_x
        return e - self.delta_x, de - self.delta_v, a_d + pull, pull

    def _advance_hedge(self, g_hat: float, tau: float, tau_sat: float, pull: float, dt_s: float) -> dict[str, float]:
        """Hedge dynamics, semi-implicit Euler at the control period; the hedge states as DofOutput.extra."""
        nu_h = g_hat * (tau_sat - tau)
        self.delta_v += dt_s * (nu_h + pull)
        self.delta_x += dt_s * self.delta_v
        return {"hedge_position": self.delta_x, "hedge_velocity": self.delta_v}

    def step(
        self, e: float, de: float, a_d: float, xi: tuple[float, float, float, float], tau_max_si: float, dt_s: float
    ) -> DofOutput:
        """update() with eq. 7, the limit and eq. 12a-c in one call of the compiled kernel
        (hil/kernel/afsm_law.py afsm_aw_step); the hedge in Python. tests/test_controllers.py holds
        it to update() within 1e-12."""
        e, de, a_d, pull = self._hedged(e, de, a_d)
        x0, x1, x2, x3 = xi
        tau_sat, tau, s, f_hat, g_hat, norm_f, norm_g, self._state = afsm_aw_step(
            e, de, a_d, x0, x1, x2, x3, self._consts, self._state, dt_s, tau_max_si / self.si_per_unit
        )
        extra = self._advance_hedge(g_hat, tau, tau_sat, pull, dt_s)
        return DofOutput(tau_sat, s, f_hat, g_hat, norm_f, norm_g, extra)

    def update(self, x: DofSample) -> DofOutput:
        """The clear version: law() and adapt() (numpy, hil/adaptation.py) around the hedge."""
        e, de, a_d, pull = self._hedged(x.e, x.de, x.a_d)
        hedged = DofSample(e=e, de=de, a_d=a_d, xi=x.xi, tau_max_si=x.tau_max_si, dt_s=x.dt_s)
        s = de + self.lam * e
        tau, f_hat, g_hat, zf, zg = self.law(hedged, s)
        tau_max = x.tau_max_si / self.si_per_unit
        tau_sat = sat(tau / tau_max) * tau_max if tau_max > 0.0 else 0.0
        self.adapt(s, tau_sat, zf, zg, x.dt_s)
        extra = self._advance_hedge(g_hat, tau, tau_sat, pull, x.dt_s)
        return DofOutput(
            tau=tau_sat,
            s=s,
            f_hat=f_hat,
            g_hat=g_hat,
            theta_f_norm=math.sqrt(float(self.theta_f @ self.theta_f)),
            theta_g_norm=math.sqrt(float(self.theta_g @ self.theta_g)),
            extra=extra,
        )
