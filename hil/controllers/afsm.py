"""Adaptive fuzzy sliding-mode controller (Section 3.3): eq. 7 with f_hat and g_hat from the
fuzzy estimators of eq. 10-11, adapted on line by eq. 12a-c (Tables 7-9).

theta_f starts at zero; theta_g at Table 9's theoretical value. For yaw the estimator's input is
the differential thruster force (Table 9: 0.0177 = 0.19 m / 10.84 kg m^2), so this law outputs
that force and declares the lever arm as `si_per_unit` (docs/paper-readings.md).
"""

from __future__ import annotations

import numpy as np

from hil.adaptation import advance_f, advance_g
from hil.config import Dof
from hil.controllers.base import DofController, DofOutput, DofSample, sat
from hil.controllers.context import ControllerContext
from hil.fuzzy import basis_for
from hil.kernel.afsm_law import afsm_step, pack_constants, pack_state


class AfsmController(DofController):
    name = "afsm"

    def __init__(self, dof: Dof, ctx: ControllerContext):
        cfg = ctx.cfg
        sg, ad = cfg.sliding[dof], cfg.adaptation[dof]
        self.dof = dof
        self.lam, self.eta, self.B = sg.lam, sg.eta, sg.B
        self.r1, self.r2, self.m_f, self.m_g, self.eps = ad.r1, ad.r2, ad.M_f, ad.M_g, ad.eps
        self.basis_f = basis_for(cfg, dof, "f")
        self.basis_g = basis_for(cfg, dof, "g")
        self.si_per_unit = ctx.lever_arm_m if dof == "yaw" else 1.0
        # the compiled kernel's view of the constants (hil/kernel/afsm_law.py); theta_f, theta_g and
        # their squared norms live in one array, replaced (never modified in place) at every step
        self._nf = self.basis_f.n_rules
        self._consts = pack_constants(
            (self.lam, self.eta, self.B, self.r1, self.r2, self.m_f, self.m_g, self.eps), self.basis_f, self.basis_g
        )
        tf0 = np.zeros(self.basis_f.n_rules)  # Table 9: void initial f_hat
        tg0 = np.full(self.basis_g.n_rules, ad.theta_g0)  # Table 9: theoretical g
        self._state = pack_state(tf0, float(tf0.dot(tf0)), tg0, float(tg0.dot(tg0)))

    @property
    def theta_f(self) -> np.ndarray:
        """Consequents of the f estimator (eq. 11), a read-only view: replace, never modify."""
        v = self._state[2 : 2 + self._nf]
        v.flags.writeable = False
        return v

    @theta_f.setter
    def theta_f(self, theta: np.ndarray) -> None:
        self._state = pack_state(theta, float(theta.dot(theta)), self.theta_g, float(self._state[1]))

    @property
    def theta_g(self) -> np.ndarray:
        """Consequents of the g estimator (eq. 11), a read-only view: replace, never modify."""
        v = self._state[2 + self._nf :]
        v.flags.writeable = False
        return v

    @theta_g.setter
    def theta_g(self, theta: np.ndarray) -> None:
        self._state = pack_state(self.theta_f, float(self._state[0]), theta, float(theta.dot(theta)))

    def law(self, x: DofSample, s: float) -> tuple[float, float, float, np.ndarray, np.ndarray]:
        """eq. 7 with the fuzzy estimates; returns (tau, f_hat, g_hat, zeta_f, zeta_g)."""
        zf = self.basis_f.zeta(x.xi)
        zg = self.basis_g.zeta(x.xi)
        f_hat = float(self.theta_f.dot(zf))  # eq. 11
        g_hat = float(self.theta_g.dot(zg))  # eq. 11, >= eps > 0 by the projection
        tau = (-f_hat + x.a_d - self.lam * x.de - self.eta * sat(self.B * s)) / g_hat  # eq. 7
        return tau, f_hat, g_hat, zf, zg

    def adapt(self, s: float, tau: float, zf: np.ndarray, zg: np.ndarray, dt: float) -> None:
        """One Euler step of eq. 12a-c with the clear numpy functions of hil/adaptation.py."""
        st = self._state
        tf, n2f = advance_f(self.theta_f, float(st[0]), s, zf, self.r1, self.m_f, dt)  # 12a
        tg, n2g = advance_g(self.theta_g, float(st[1]), s, zg, tau, self.r2, self.m_g, self.eps, dt)  # 12b-c
        self._state = pack_state(tf, n2f, tg, n2g)

    def update(self, x: DofSample) -> DofOutput:
        return self.step(x.e, x.de, x.a_d, x.xi, x.tau_max_si, x.dt_s)

    def step(
        self, e: float, de: float, a_d: float, xi: tuple[float, float, float, float], tau_max_si: float, dt_s: float
    ) -> DofOutput:
        """law() then adapt() in one call of the compiled kernel (hil/kernel/afsm_law.py, the same
        equations; tests/test_controllers.py holds it to eq. 7 + hil/adaptation.py within 1e-12)."""
        x0, x1, x2, x3 = xi
        tau, s, f_hat, g_hat, norm_f, norm_g, self._state = afsm_step(
            e, de, a_d, x0, x1, x2, x3, self._consts, self._state, dt_s
        )
        return DofOutput(tau, s, f_hat, g_hat, norm_f, norm_g)
