"""Adaptation law of the fuzzy consequents, eq. 12a-c, with discrete-time projection.

    theta_f' = r1 s zeta                      inside, or on the sphere moving inward   # 12a
             = P{r1 s zeta}                   on the sphere |theta_f| = M_f moving outward
    theta_g' = r2 s zeta tau  (same projection on |theta_g| = M_g)                      # 12b
    theta_g,j' = max(0, r2 s zeta_j tau) when theta_g,j = eps                           # 12c
    P{y} = y - theta theta^T y / |theta|^2

The law keeps |theta| <= M and theta_g >= eps only in continuous time; after each Euler step the
parameters are projected back onto {|theta| <= M} (and {theta_g,j >= eps}) exactly (issue 2).
Pure functions: new arrays out, inputs untouched.
"""
from __future__ import annotations

import math

import numpy as np


def _project_ball(theta: np.ndarray, m: float) -> np.ndarray:
    n = math.sqrt(float(theta @ theta))
    return theta * (m / n) if n > m else theta


def project_f(theta: np.ndarray, m_f: float) -> np.ndarray:
    """Euclidean projection onto {|theta| <= M_f}."""
    return _project_ball(theta, m_f)


def project_g(theta: np.ndarray, m_g: float, eps: float) -> np.ndarray:
    """Euclidean projection onto {|theta| <= M_g} intersected with {theta_j >= eps}.

    Clip to eps, then scale the free elements onto the sphere; repeat while scaling pushes a
    free element below eps (at most n rounds). Needs M_g^2 >= n eps^2 (Table 7: 2 g0 vs g0/2).
    """
    t = np.maximum(theta, eps)
    m2 = m_g * m_g
    for _ in range(t.size):
        n2 = float(t @ t)
        if n2 <= m2:
            return t
        free = t > eps
        clipped = t.size - int(free.sum())
        rest = m2 - clipped * eps * eps
        tf = t[free]
        scale = math.sqrt(max(rest, 0.0) / float(tf @ tf))
        t = t.copy()
        t[free] = np.maximum(tf * scale, eps)
    return t


def _tangential(theta: np.ndarray, rate: np.ndarray, m: float) -> np.ndarray:
    """Apply the projection operator P{.} when on (or beyond) the sphere and moving outward."""
    n2 = float(theta @ theta)
    if n2 >= m * m * (1.0 - 1e-12):
        outward = float(theta @ rate)
        if outward > 0.0:
            return rate - theta * (outward / n2)
    return rate


def step_theta_f(theta_f: np.ndarray, s: float, zeta: np.ndarray, r1: float, m_f: float, dt: float) -> np.ndarray:
    """One Euler step of eq. 12a followed by projection onto |theta_f| <= M_f."""
    rate = _tangential(theta_f, (r1 * s) * zeta, m_f)
    return project_f(theta_f + dt * rate, m_f)


def step_theta_g(theta_g: np.ndarray, s: float, zeta: np.ndarray, tau: float, r2: float, m_g: float,
                 eps: float, dt: float) -> np.ndarray:
    """One Euler step of eq. 12b-c followed by projection onto the admissible set."""
    rate = _tangential(theta_g, (r2 * s * tau) * zeta, m_g)
    at_floor = theta_g <= eps
    if at_floor.any():
        rate = np.where(at_floor & (rate < 0.0), 0.0, rate)   # eq. 12c: at eps, only upward
    return project_g(theta_g + dt * rate, m_g, eps)
