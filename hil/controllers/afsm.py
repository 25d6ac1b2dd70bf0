"""Adaptive fuzzy sliding-mode controller (Section 3.3): eq. 7 with f_hat and g_hat from the
fuzzy estimators of eq. 10-11, adapted on line by eq. 12a-c (Tables 7-9).

theta_f starts at zero; theta_g at Table 9's theoretical value. For yaw the estimator's input is
the differential thruster force (Table 9: 0.0177 = 0.19 m / 10.84 kg m^2), so this law outputs
that force and declares the lever arm as `si_per_unit` (docs/paper-readings.md).
"""
from __future__ import annotations

import math

import numpy as np

from hil.adaptation import advance_f, advance_g
from hil.controllers.base import DofController, DofOutput, DofSample, sat
from hil.controllers.context import ControllerContext
from hil.fuzzy import basis_for
from hil.kernel.afsm_law import afsm_step, pack_basis


class AfsmController(DofController):
    name = "afsm"

    def __init__(self, dof: str, ctx: ControllerContext):
        cfg = ctx.cfg
        sg, ad = cfg.sliding[dof], cfg.adaptation[dof]
        self.dof = dof
        self.lam, self.eta, self.B = sg.lam, sg.eta, sg.B
        self.r1, self.r2, self.m_f, self.m_g, self.eps = ad.r1, ad.r2, ad.M_f, ad.M_g, ad.eps
        self.basis_f = basis_for(cfg, dof, "f")
        self.basis_g = basis_for(cfg, dof, "g")
        self.theta_f = np.zeros(self.basis_f.n_rules)                 # Table 9: void initial f_hat
        self.theta_g = np.full(self.basis_g.n_rules, ad.theta_g0)     # Table 9: theoretical g
        self.si_per_unit = ctx.lever_arm_m if dof == "yaw" else 1.0
        # squared norms of theta carried between steps (theta arrays are never mutated in place,
        # only replaced; a replaced array is noticed by identity and its norm recomputed)
        self._tf_seen: np.ndarray | None = None
        self._tg_seen: np.ndarray | None = None
        self._n2_f = self._n2_g = 0.0
        # the compiled kernel's view of the same constants (hil/kernel/afsm_law.py)
        self._gains = tuple(float(g) for g in (self.lam, self.eta, self.B, self.r1, self.r2, self.m_f, self.m_g,
                                               self.eps))
        self._basis_f, self._basis_g = pack_basis(self.basis_f), pack_basis(self.basis_g)

    def law(self, x: DofSample, s: float) -> tuple[float, float, float, np.ndarray, np.ndarray]:
        """eq. 7 with the fuzzy estimates; returns (tau, f_hat, g_hat, zeta_f, zeta_g)."""
        zf = self.basis_f.zeta(x.xi)
        zg = self.basis_g.zeta(x.xi)
        f_hat = float(self.theta_f.dot(zf))     # eq. 11
        g_hat = float(self.theta_g.dot(zg))     # eq. 11, >= eps > 0 by the projection
        tau = (-f_hat + x.a_d - self.lam * x.de - self.eta * sat(self.B * s)) / g_hat   # eq. 7
        return tau, f_hat, g_hat, zf, zg

    def _norms2(self) -> tuple[float, float]:
        """|theta_f|^2, |theta_g|^2, carried from the last adapt unless theta was replaced."""
        tf, tg = self.theta_f, self.theta_g
        if tf is not self._tf_seen:
            self._tf_seen, self._n2_f = tf, float(tf.dot(tf))
        if tg is not self._tg_seen:
            self._tg_seen, self._n2_g = tg, float(tg.dot(tg))
        return self._n2_f, self._n2_g

    def adapt(self, s: float, tau: float, zf: np.ndarray, zg: np.ndarray, dt: float) -> None:
        n2f, n2g = self._norms2()
        self.theta_f, self._n2_f = advance_f(self.theta_f, n2f, s, zf, self.r1, self.m_f, dt)             # 12a
        self.theta_g, self._n2_g = advance_g(self.theta_g, n2g, s, zg, tau, self.r2, self.m_g, self.eps, dt)  # 12b-c
        self._tf_seen, self._tg_seen = self.theta_f, self.theta_g

    def update(self, x: DofSample) -> DofOutput:
        return self.step(x.e, x.de, x.a_d, x.xi, x.tau_max_si, x.dt_s)

    def step(self, e: float, de: float, a_d: float, xi: tuple[float, float, float, float], tau_max_si: float,
             dt_s: float) -> DofOutput:
        """law() then adapt() in one call of the compiled kernel (hil/kernel/afsm_law.py, the same
        equations; tests/test_kernel_afsm.py holds it to law() + adapt() within 1e-12 relative)."""
        theta_f, theta_g = self.theta_f, self.theta_g
        if theta_f is not self._tf_seen:                # _norms2(), inline
            self._tf_seen, self._n2_f = theta_f, float(theta_f.dot(theta_f))
        if theta_g is not self._tg_seen:
            self._tg_seen, self._n2_g = theta_g, float(theta_g.dot(theta_g))
        x0, x1, x2, x3 = xi
        tau, s, f_hat, g_hat, tf, tg, n2f, n2g = afsm_step(
            float(e), float(de), float(a_d), float(x0), float(x1), float(x2), float(x3), self._gains,
            self._basis_f, self._basis_g, theta_f, theta_g, self._n2_f, self._n2_g, float(dt_s))
        self.theta_f, self.theta_g = self._tf_seen, self._tg_seen = tf, tg
        self._n2_f, self._n2_g = n2f, n2g
        return DofOutput(tau, s, f_hat, g_hat, math.sqrt(n2f), math.sqrt(n2g))


