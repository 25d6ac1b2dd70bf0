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


def _project_g(theta: np.ndarray, m_g: float, eps: float) -> tuple[np.ndarray, float]:
    """project_g, also returning the squared norm of the result (bit-equal to t @ t)."""
    t = theta if min(theta.tolist()) > eps else np.maximum(theta, eps)
    m2 = m_g * m_g
    for _ in range(t.size):
        n2 = float(t.dot(t))
        if n2 <= m2:
            return t, n2
        free = t > eps
        clipped = t.size - int(free.sum())
        rest = m2 - clipped * eps * eps
        tf = t[free]
        scale = math.sqrt(max(rest, 0.0) / float(tf.dot(tf)))
        t = t.copy()
        t[free] = np.maximum(tf * scale, eps)
    return t, float(t.dot(t))


def project_g(theta: np.ndarray, m_g: float, eps: float) -> np.ndarray:
    """Euclidean projection onto {|theta| <= M_g} intersected with {theta_j >= eps}.

    Clip to eps, then scale the free elements onto the sphere; repeat while scaling pushes a
    free element below eps (at most n rounds). Needs M_g^2 >= n eps^2 (Table 7: 2 g0 vs g0/2).
    """
    return _project_g(theta, m_g, eps)[0]


def _tangential(theta: np.ndarray, rate: np.ndarray, m: float, n2: float) -> np.ndarray:
    """Apply the projection operator P{.} when on (or beyond) the sphere and moving outward.

    n2: |theta|^2, as float(theta @ theta) (passed in so a caller can carry it between steps).
    """
    if n2 >= m * m * (1.0 - 1e-12):
        outward = float(theta.dot(rate))
        if outward > 0.0:
            return rate - theta * (outward / n2)
    return rate


def advance_f(
    theta_f: np.ndarray, n2: float, s: float, zeta: np.ndarray, r1: float, m_f: float, dt: float
) -> tuple[np.ndarray, float]:
    """step_theta_f given n2 = |theta_f|^2; returns (new theta_f, its |.|^2) for the next step.

    Same arithmetic as step_theta_f operation for operation (bit-identical results); only the
    squared norm is carried instead of recomputed, which saves a dot product per step.
    """
    rate = (r1 * s) * zeta
    if n2 >= m_f * m_f * (1.0 - 1e-12):  # P{.} of _tangential
        outward = float(theta_f.dot(rate))
        if outward > 0.0:
            rate = rate - theta_f * (outward / n2)
    t = theta_f + dt * rate
    n2 = float(t.dot(t))
    n = math.sqrt(n2)
    if n > m_f:
        t = t * (m_f / n)
        n2 = float(t.dot(t))
    return t, n2


def advance_g(
    theta_g: np.ndarray, n2: float, s: float, zeta: np.ndarray, tau: float, r2: float, m_g: float, eps: float, dt: float
) -> tuple[np.ndarray, float]:
    """step_theta_g given n2 = |theta_g|^2; returns (new theta_g, its |.|^2) (bit-identical)."""
    arr, _, n2 = advance_g_lists(theta_g, theta_g.tolist(), n2, s, zeta.tolist(), tau, r2, m_g, eps, dt)
    return arr, n2


def advance_g_lists(
    theta_g: np.ndarray,
    tl: list[float],
    n2: float,
    s: float,
    zl: list[float],
    tau: float,
    r2: float,
    m_g: float,
    eps: float,
    dt: float,
) -> tuple[np.ndarray, list[float], float]:
    """advance_g with theta_g and zeta also given as lists (tl == theta_g.tolist(), zl the zeta);
    returns (new theta_g, the same as a list, its |.|^2).

    theta_g has a handful of elements (3 in Table 7), so the element-wise arithmetic runs on
    Python floats (same IEEE operations as numpy's, element by element) and numpy only for the
    dot products (whose summation order, OpenBLAS's, must stay the same).
    """
    c = r2 * s * tau
    if n2 >= m_g * m_g * (1.0 - 1e-12):  # P{.} of _tangential
        rate = [c * z for z in zl]
        outward = float(theta_g.dot(np.fromiter(rate, float, len(rate))))
        if outward > 0.0:
            q = outward / n2
            rate = [r - t * q for r, t in zip(rate, tl)]
    else:
        rate = None
    # eq. 12c (at eps, only upward: a negative rate is zeroed where t <= eps; a no-op where no
    # element is at eps), then the Euler step and np.maximum(., eps), element by element
    if rate is None:
        new = [
            eps if (v := t + dt * (0.0 if ((r := c * z) < 0.0 and t <= eps) else r)) < eps else v
            for t, z in zip(tl, zl)
        ]
    else:
        new = [eps if (v := t + dt * (0.0 if (r < 0.0 and t <= eps) else r)) < eps else v for t, r in zip(tl, rate)]
    arr = np.fromiter(new, float, len(new))
    n2 = float(arr.dot(arr))
    if n2 <= m_g * m_g:
        return arr, new, n2
    arr, n2 = _project_g(arr, m_g, eps)
    return arr, arr.tolist(), n2


def step_theta_f(theta_f: np.ndarray, s: float, zeta: np.ndarray, r1: float, m_f: float, dt: float) -> np.ndarray:
    """One Euler step of eq. 12a followed by projection onto |theta_f| <= M_f."""
    return advance_f(theta_f, float(theta_f @ theta_f), s, zeta, r1, m_f, dt)[0]


def step_theta_g(
    theta_g: np.ndarray, s: float, zeta: np.ndarray, tau: float, r2: float, m_g: float, eps: float, dt: float
) -> np.ndarray:
    """One Euler step of eq. 12b-c followed by projection onto the admissible set."""
    return advance_g(theta_g, float(theta_g @ theta_g), s, zeta, tau, r2, m_g, eps, dt)[0]
