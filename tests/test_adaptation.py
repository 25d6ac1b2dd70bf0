"""Adaptation law eq. 12a-c with discrete projection: the invariants hold after every step."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.adaptation import project_f, project_g, step_theta_f, step_theta_g
from hil.config import DOFS, load_controllers, load_vehicle
from hil.controllers import make
from hil.controllers.base import DofSample
from hil.controllers.context import ControllerContext
from hil.fuzzy import basis_for

CFG = load_controllers()
CTX = ControllerContext(CFG, load_vehicle().nominal, 0.1919)
REL = 1e-12

bounded = st.floats(-1e6, 1e6, allow_nan=False)
speeds = st.floats(-5.0, 5.0, allow_nan=False)
steps = st.lists(st.tuples(bounded, bounded, st.tuples(speeds, speeds, speeds, speeds)), min_size=1, max_size=60)


def _admissible(tf, tg, ad):
    assert math.sqrt(float(tf @ tf)) <= ad.M_f * (1 + REL)
    assert math.sqrt(float(tg @ tg)) <= ad.M_g * (1 + REL)
    assert float(tg.min()) >= ad.eps * (1 - REL)


# --- the straightforward version of eq. 12 (before the hot path was optimised) -------------------
def _ref_project_g(theta, m_g, eps):
    t = np.maximum(theta, eps)
    m2 = m_g * m_g
    for _ in range(t.size):
        if float(t @ t) <= m2:
            return t
        free = t > eps
        rest = m2 - (t.size - int(free.sum())) * eps * eps
        tf = t[free]
        t = t.copy()
        t[free] = np.maximum(tf * math.sqrt(max(rest, 0.0) / float(tf @ tf)), eps)
    return t


def _ref_tangential(theta, rate, m):
    n2 = float(theta @ theta)
    if n2 >= m * m * (1.0 - 1e-12):
        outward = float(theta @ rate)
        if outward > 0.0:
            return rate - theta * (outward / n2)
    return rate


def _ref_step_f(theta, s, zeta, r1, m_f, dt):
    t = theta + dt * _ref_tangential(theta, (r1 * s) * zeta, m_f)
    n = math.sqrt(float(t @ t))
    return t * (m_f / n) if n > m_f else t


def _ref_step_g(theta, s, zeta, tau, r2, m_g, eps, dt):
    rate = _ref_tangential(theta, (r2 * s * tau) * zeta, m_g)
    at = theta <= eps
    if at.any():
        rate = np.where(at & (rate < 0.0), 0.0, rate)
    return _ref_project_g(theta + dt * rate, m_g, eps)


@settings(max_examples=150, deadline=None)
@given(dof=st.sampled_from(DOFS), seq=steps)
def test_raw_steps_keep_theta_in_the_admissible_set_after_every_step(dof, seq):
    ad = CFG.adaptation[dof]
    bf, bg = basis_for(CFG, dof, "f"), basis_for(CFG, dof, "g")
    tf, tg = np.zeros(bf.n_rules), np.full(bg.n_rules, ad.theta_g0)
    for s, tau, xi in seq:
        tf = step_theta_f(tf, s, bf.zeta(xi), ad.r1, ad.M_f, 0.1)
        tg = step_theta_g(tg, s, bg.zeta(xi), tau, ad.r2, ad.M_g, ad.eps, 0.1)
        _admissible(tf, tg, ad)


@settings(max_examples=150, deadline=None)
@given(dof=st.sampled_from(DOFS), seq=steps)
def test_steps_are_bit_identical_to_the_straightforward_law(dof, seq):
    ad = CFG.adaptation[dof]
    bf, bg = basis_for(CFG, dof, "f"), basis_for(CFG, dof, "g")
    tf, tg = np.zeros(bf.n_rules), np.full(bg.n_rules, ad.theta_g0)
    rf, rg = tf, tg
    for s, tau, xi in seq:
        zf, zg = bf.zeta(xi), bg.zeta(xi)
        tf, rf = step_theta_f(tf, s, zf, ad.r1, ad.M_f, 0.1), _ref_step_f(rf, s, zf, ad.r1, ad.M_f, 0.1)
        tg = step_theta_g(tg, s, zg, tau, ad.r2, ad.M_g, ad.eps, 0.1)
        rg = _ref_step_g(rg, s, zg, tau, ad.r2, ad.M_g, ad.eps, 0.1)
        assert np.array_equal(tf, rf) and np.array_equal(tg, rg)


@settings(max_examples=100, deadline=None)
@given(
    dof=st.sampled_from(("surge", "heave", "yaw")),
    name=st.sampled_from(("afsm", "afsm-aw")),
    seq=st.lists(
        st.tuples(bounded, bounded, bounded, st.tuples(speeds, speeds, speeds, speeds)), min_size=1, max_size=60
    ),
)
def test_controller_update_keeps_theta_admissible_after_every_step(dof, name, seq):
    ad = CFG.adaptation[dof]
    c = make(name, dof, ctx=CTX)
    for e, de, a_d, xi in seq:
        out = c.update(DofSample(e=e, de=de, a_d=a_d, xi=xi, tau_max_si=100.0, dt_s=CFG.control_period_s))
        _admissible(c.theta_f, c.theta_g, ad)
        assert math.isfinite(out.tau) and out.g_hat >= ad.eps * (1 - REL)
        np.testing.assert_allclose(out.theta_f_norm, math.sqrt(float(c.theta_f @ c.theta_f)), rtol=1e-15)
        np.testing.assert_allclose(out.theta_g_norm, math.sqrt(float(c.theta_g @ c.theta_g)), rtol=1e-15)


def test_adaptation_actually_moves_theta_so_the_bounds_are_exercised():
    ad = CFG.adaptation["yaw"]
    c = make("afsm", "yaw", ctx=CTX)
    for _ in range(200):
        c.update(DofSample(e=5.0, de=5.0, a_d=0.0, xi=(0.0, 0.0, 0.0, 0.7), tau_max_si=100.0, dt_s=0.1))
    np.testing.assert_allclose(math.sqrt(float(c.theta_f @ c.theta_f)), ad.M_f, rtol=1e-9)
    assert float(c.theta_g.min()) <= ad.eps * (1 + 1e-9) or math.sqrt(float(c.theta_g @ c.theta_g)) >= ad.M_g * (
        1 - 1e-9
    )


vec = st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=1, max_size=8).map(np.array)


@settings(max_examples=300, deadline=None)
@given(theta=vec, m=st.floats(0.01, 1.0), k=st.floats(0.0, 0.999))
def test_project_g_lands_in_both_constraints_and_is_idempotent(theta, m, k):
    eps = k * m / math.sqrt(theta.size)  # the set {|t| <= m, t >= eps} is non-empty
    p = project_g(theta, m, eps)
    assert math.sqrt(float(p @ p)) <= m * (1 + REL)
    assert float(p.min()) >= eps
    np.testing.assert_allclose(project_g(p, m, eps), p, rtol=1e-12, atol=0.0)
    inside = np.maximum(theta, eps)
    if float(inside @ inside) <= m * m:  # already admissible after the clip: untouched
        np.testing.assert_array_equal(p, inside)


@settings(max_examples=200, deadline=None)
@given(theta=vec, m=st.floats(0.01, 1.0))
def test_project_f_is_the_ball_projection(theta, m):
    p = project_f(theta, m)
    assert math.sqrt(float(p @ p)) <= m * (1 + REL)
    np.testing.assert_allclose(project_f(p, m), p, rtol=1e-12)
    if float(theta @ theta) > m * m:
        np.testing.assert_allclose(p / np.linalg.norm(p), theta / np.linalg.norm(theta), rtol=1e-12, atol=1e-15)
