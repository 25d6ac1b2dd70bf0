"""The AFSM control call compiled: fuzzy basis (eq. 10), estimates (eq. 11), the law (eq. 7) and
one Euler step of the adaptation law with its projections (eq. 12a-c), in one call per DOF.

The same arithmetic as the clear versions (hil/fuzzy.py FuzzyBasis.zeta, hil/adaptation.py
advance_f / advance_g, AfsmController.law + adapt), operation for operation, except the dot
products theta . zeta: numpy's go through BLAS with its own summation order, these are plain
left-to-right sums (so results agree to rounding, 1e-12 relative, not bit for bit;
tests/test_kernel_afsm.py). numpy's pairwise sum of the rule firings is reproduced exactly.

A rule base is packed into one float64 array by `pack_basis`:
    [n_sets, then per set: input index, lo, hi, -1/(2 sigma^2), n_centres, centres...]
"""

from __future__ import annotations

import math

import numpy as np

from hil.kernel import njit


def pack_basis(basis) -> np.ndarray:
    """FuzzyBasis -> the packed array (see module docstring)."""
    out = [float(len(basis._fast))]
    for i, lo, hi, k, centres in basis._fast:
        out += [float(i), lo, hi, k, float(len(centres)), *centres]
    return np.array(out, dtype=np.float64)


@njit(cache=True)
def _pairwise_sum(a, n):
    """numpy's pairwise sum of n <= 128 float64 (its 8-accumulator unrolled loop), bit for bit."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    r0, r1, r2, r3, r4, r5, r6, r7 = a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]
    i = 8
    while i < n - (n % 8):
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[i]
        i += 1
    return res


@njit(cache=True)
def zeta(spec, x0, x1, x2, x3):
    """Normalised firing strengths of the packed rule base for xi = (u, v, w m/s, r rad/s), eq. 10."""
    xi = (x0, x1, x2, x3)
    n_sets = int(spec[0])
    n_rules = 1
    most = 1
    pos = 1
    for _j in range(n_sets):
        nc = int(spec[pos + 4])
        n_rules *= nc
        most = max(most, nc)
        pos += 5 + nc
    z = np.empty(n_rules)
    mu = np.empty(most)  # one set's memberships, each exp computed once (not once per rule)
    z[0] = 1.0
    size = 1
    pos = 1
    for j in range(n_sets):
        i, lo, hi, k, nc = int(spec[pos]), spec[pos + 1], spec[pos + 2], spec[pos + 3], int(spec[pos + 4])
        x = xi[i]
        x = lo if x < lo else (hi if x > hi else x)
        for m in range(nc):
            d = x - spec[pos + 5 + m]
            mu[m] = math.exp(k * d * d)
        # outer product in C order (this set fastest): rule (a, m) = z[a] * mu_m, in place from the end
        for a in range(size - 1, -1, -1):
            za = z[a]
            for m in range(nc - 1, -1, -1):
                z[a * nc + m] = mu[m] if j == 0 else za * mu[m]
        size *= nc
        pos += 5 + nc
    total = _pairwise_sum(z, n_rules)
    for r in range(n_rules):
        z[r] = z[r] / total
    return z


@njit(cache=True)
def _dot(a, b):
    acc = 0.0
    for i in range(a.shape[0]):
        acc += a[i] * b[i]
    return acc


@njit(cache=True)
def _tangential(theta, rate, m, n2):
    """adaptation._tangential in place on rate: P{rate} = rate - theta theta^T rate / |theta|^2 when
    theta is on (or beyond) the sphere |theta| = M and the rate points outward."""
    if n2 >= m * m * (1.0 - 1e-12):
        outward = _dot(theta, rate)
        if outward > 0.0:
            q = outward / n2
            for i in range(theta.shape[0]):
                rate[i] = rate[i] - theta[i] * q


@njit(cache=True)
def _advance_f(theta, n2, s, zf, r1, m_f, dt, t):
    """adaptation.advance_f into t: eq. 12a, P{.} on the sphere, Euler step, projection onto
    |theta| <= M_f; returns |t|^2."""
    n = theta.shape[0]
    rate = (r1 * s) * zf
    _tangential(theta, rate, m_f, n2)
    for i in range(n):
        t[i] = theta[i] + dt * rate[i]
    n2 = _dot(t, t)
    norm = math.sqrt(n2)
    if norm > m_f:
        c = m_f / norm
        for i in range(n):
            t[i] = t[i] * c
        n2 = _dot(t, t)
    return n2


@njit(cache=True)
def _project_g(t, m_g, eps):
    """adaptation._project_g on t in place; returns |t|^2."""
    n = t.shape[0]
    if t.min() <= eps:
        for i in range(n):
            t[i] = max(t[i], eps)
    m2 = m_g * m_g
    for _ in range(n):
        n2 = _dot(t, t)
        if n2 <= m2:
            return n2
        clipped = 0
        tf2 = 0.0
        for i in range(n):
            if t[i] > eps:
                tf2 += t[i] * t[i]
            else:
                clipped += 1
        rest = m2 - clipped * eps * eps
        scale = math.sqrt(max(rest, 0.0) / tf2)
        for i in range(n):
            if t[i] > eps:
                t[i] = max(t[i] * scale, eps)
    return _dot(t, t)


@njit(cache=True)
def _advance_g(theta, n2, s, zg, tau, r2, m_g, eps, dt, t):
    """adaptation.advance_g into t: eq. 12b-c, P{.} on the sphere, Euler step, projection
    (>= eps, <= M_g); returns |t|^2."""
    n = theta.shape[0]
    c = r2 * s * tau
    rate = c * zg
    _tangential(theta, rate, m_g, n2)
    for i in range(n):
        r = rate[i]
        ti = theta[i]
        v = ti + dt * (0.0 if (r < 0.0 and ti <= eps) else r)  # eq. 12c: at eps, only upward
        t[i] = eps if v < eps else v
    n2 = _dot(t, t)
    if n2 <= m_g * m_g:
        return n2
    return _project_g(t, m_g, eps)


GAINS = ("lam", "eta", "B", "r1", "r2", "m_f", "m_g", "eps")
HEAD = len(GAINS) + 3  # gains, n_f, n_g, length of the packed f basis


def pack_constants(gains: tuple[float, ...], basis_f, basis_g) -> np.ndarray:
    """One float64 array of a DOF's AFSM constants: GAINS, the rule counts, both packed bases."""
    bf, bg = pack_basis(basis_f), pack_basis(basis_g)
    head = [float(g) for g in gains] + [float(basis_f.n_rules), float(basis_g.n_rules), float(bf.size)]
    return np.concatenate([np.array(head), bf, bg])


def pack_state(theta_f: np.ndarray, n2f: float, theta_g: np.ndarray, n2g: float) -> np.ndarray:
    """The adapted parameters as one array: [|theta_f|^2, |theta_g|^2, theta_f..., theta_g...]."""
    return np.concatenate([np.array([n2f, n2g]), theta_f, theta_g])


@njit(cache=True)
def _law(e, de, a_d, x0, x1, x2, x3, consts, state):
    """eq. 7 with the fuzzy estimates of eq. 10-11: (tau, s, f_hat, g_hat, zeta_f, zeta_g)."""
    lam, eta, b = consts[0], consts[1], consts[2]
    nf, ng, lf = int(consts[8]), int(consts[9]), int(consts[10])
    basis_f = consts[HEAD : HEAD + lf]
    basis_g = consts[HEAD + lf :]
    s = de + lam * e
    zf = zeta(basis_f, x0, x1, x2, x3)
    zg = zeta(basis_g, x0, x1, x2, x3)
    f_hat = _dot(state[2 : 2 + nf], zf)  # eq. 11
    g_hat = _dot(state[2 + nf : 2 + nf + ng], zg)  # eq. 11, >= eps > 0 by the projection
    bs = b * s
    sat = 1.0 if bs > 1.0 else (-1.0 if bs < -1.0 else bs)
    tau = (-f_hat + a_d - lam * de - eta * sat) / g_hat  # eq. 7
    return tau, s, f_hat, g_hat, zf, zg


@njit(cache=True)
def _adapted(consts, state, s, zf, zg, tau, dt):
    """One Euler step of eq. 12a-c with the demand ``tau`` they see: the new state (a new array)."""
    r1, r2, m_f, m_g, eps = consts[3], consts[4], consts[5], consts[6], consts[7]
    nf, ng = int(consts[8]), int(consts[9])
    out = np.empty_like(state)
    out[0] = _advance_f(state[2 : 2 + nf], state[0], s, zf, r1, m_f, dt, out[2 : 2 + nf])  # 12a
    out[1] = _advance_g(
        state[2 + nf : 2 + nf + ng], state[1], s, zg, tau, r2, m_g, eps, dt, out[2 + nf : 2 + nf + ng]
    )  # 12b-c
    return out


@njit(cache=True)
def afsm_step(e, de, a_d, x0, x1, x2, x3, consts, state, dt):
    """One control period of one DOF: (tau, s, f_hat, g_hat, |theta_f'|, |theta_g'|, new state) for the
    errors e = x - x_d, de = v - v_d and the reference acceleration a_d (SI), xi = (x0..x3), step dt (s).

    consts from pack_constants, state from pack_state (not modified: the new state is a new array).
    """
    tau, s, f_hat, g_hat, zf, zg = _law(e, de, a_d, x0, x1, x2, x3, consts, state)
    out = _adapted(consts, state, s, zf, zg, tau, dt)
    return tau, s, f_hat, g_hat, math.sqrt(out[0]), math.sqrt(out[1]), out


@njit(cache=True)
def afsm_aw_step(e, de, a_d, x0, x1, x2, x3, consts, state, dt, tau_max):
    """afsm_step for `afsm-aw` (hil/controllers/afsm_aw.py): the errors and a_d are the hedged ones, the
    demand is limited to +-tau_max (the law's own unit; 0 when tau_max <= 0) and the adaptation sees the
    limited demand. Returns (tau_sat, tau, s, f_hat, g_hat, |theta_f'|, |theta_g'|, new state)."""
    tau, s, f_hat, g_hat, zf, zg = _law(e, de, a_d, x0, x1, x2, x3, consts, state)
    if tau_max > 0.0:
        r = tau / tau_max
        tau_sat = (1.0 if r > 1.0 else (-1.0 if r < -1.0 else r)) * tau_max
    else:
        tau_sat = 0.0
    out = _adapted(consts, state, s, zf, zg, tau_sat, dt)
    return tau_sat, tau, s, f_hat, g_hat, math.sqrt(out[0]), math.sqrt(out[1]), out
