"""The plant's sub-steps compiled: eq. 2 + tank kinematics, RK4, propeller first-order loop,
tank contact; the same equations, operation for operation, as hil/plant.py (the clear version).

Arguments are flat tuples of floats, so one call advances n sub-steps without a Python object
per sub-step:
    p      PARAMS order (PlantParams packed by `pack`), SI units
    s      (u, v, w m/s, r rad/s, x, y, depth m, psi rad)     body velocities, tank pose
    om     propeller speeds at the start (rad/s, port, stbd, vfwd, vaft)
    cmd    propeller-speed commands held over the n sub-steps (rad/s)
Returns (s, om, surface, floor, wall, surge_distance_m) after n sub-steps of dt seconds; the
contact flags are OR-ed over the sub-steps and surge_distance_m accumulates dt * u per sub-step
from the value passed in (World.advance's bookkeeping, in the same order).
"""

from __future__ import annotations

import math

from hil.kernel import njit

PARAMS = (
    "m_u",
    "m_v",
    "m_w",
    "i_r",
    "x_u",
    "x_v",
    "x_w",
    "x_r",
    "tether_N_per_m_s",
    "down_force_N",
    "current_n",
    "current_e",
    "current_d",
    "c_t",
    "k_advance",
    "lever_arm_m",
    "speed_tau_s",
    "coriolis_surge_kg",
    "coriolis_yaw_kg",
    "skew",
    "centre_radius_max_m",
    "depth_min_m",
    "depth_max_m",
)


def pack(p) -> tuple[float, ...]:
    """PlantParams -> the flat tuple of PARAMS (booleans as 0.0 / 1.0)."""
    cn, ce, cd = p.current_tank_m_s
    vals = {"current_n": cn, "current_e": ce, "current_d": cd, "skew": 1.0 if p.skew else 0.0}
    return tuple(float(vals[k]) if k in vals else float(getattr(p, k)) for k in PARAMS)


@njit(cache=True)
def _thrust(c_t, k_adv, omega, advance):
    """Bilinear thruster T = C_t w|w| - k |w| V_a (N); plant.thrust_N."""
    return c_t * omega * abs(omega) - k_adv * abs(omega) * advance


@njit(cache=True)
def derivatives(p, u, v, w, r, psi, o0, o1, o2, o3):
    """d/dt of (u, v, w, r, x, y, depth, psi); plant.derivatives (eq. 2 + kinematics)."""
    m_u, m_v, m_w, i_r = p[0], p[1], p[2], p[3]
    c = math.cos(psi)
    sn = math.sin(psi)
    ur = u - (c * p[10] + sn * p[11])  # relative velocity nu_r = nu - nu_c
    vr = v - (-sn * p[10] + c * p[11])
    wr = w - p[12]
    c_t, k_adv, d = p[13], p[14], p[15]
    tp = _thrust(c_t, k_adv, o0, ur + r * d)  # plant.body_forces
    ts = _thrust(c_t, k_adv, o1, ur - r * d)
    tf = _thrust(c_t, k_adv, o2, wr)
    ta = _thrust(c_t, k_adv, o3, wr)
    tau_u = tp + ts
    tau_w = tf + ta
    tau_r = d * (tp - ts)
    if p[19] != 0.0:  # plant.coriolis, skew-symmetric (Fossen 6.43)
        cu = -m_v * vr * r
        cv = m_u * ur * r
        cr = (m_v - m_u) * ur * vr
    else:  # Table 3 as printed
        cu = -p[17] * vr * r
        cv = m_u * ur * r
        cr = p[18] * ur * vr
    k = p[8]
    du = (tau_u - cu - p[4] * abs(ur) * ur - k * ur) / m_u
    dv = (-cv - p[5] * abs(vr) * vr - k * vr) / m_v
    dw = (tau_w - p[6] * abs(wr) * wr - k * wr + p[9]) / m_w
    dr = (tau_r - cr - p[7] * abs(r) * r) / i_r
    return du, dv, dw, dr, c * u - sn * v, sn * u + c * v, w, r


@njit(cache=True)
def integrate(p, s, om, cmd, dt, n, surge_distance_m):
    """n RK4 sub-steps of dt (s) with the propeller loop solved exactly; plant.step + plant._bound."""
    u, v, w, r, x, y, z, psi = s
    o0, o1, o2, o3 = om
    c0, c1, c2, c3 = cmd
    a = math.exp(-0.5 * dt / p[16])
    a2 = a * a
    h = 0.5 * dt
    d6 = dt / 6.0
    surface = False
    floor = False
    wall = False
    for _ in range(n):
        m0, m1, m2, m3 = c0 + (o0 - c0) * a, c1 + (o1 - c1) * a, c2 + (o2 - c2) * a, c3 + (o3 - c3) * a
        e0, e1, e2, e3 = c0 + (o0 - c0) * a2, c1 + (o1 - c1) * a2, c2 + (o2 - c2) * a2, c3 + (o3 - c3) * a2
        k1 = derivatives(p, u, v, w, r, psi, o0, o1, o2, o3)
        k2 = derivatives(p, u + h * k1[0], v + h * k1[1], w + h * k1[2], r + h * k1[3], psi + h * k1[7], m0, m1, m2, m3)
        k3 = derivatives(p, u + h * k2[0], v + h * k2[1], w + h * k2[2], r + h * k2[3], psi + h * k2[7], m0, m1, m2, m3)
        k4 = derivatives(
            p, u + dt * k3[0], v + dt * k3[1], w + dt * k3[2], r + dt * k3[3], psi + dt * k3[7], e0, e1, e2, e3
        )
        u = u + d6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        v = v + d6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        w = w + d6 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        r = r + d6 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
        x = x + d6 * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4])
        y = y + d6 * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5])
        z = z + d6 * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6])
        psi = psi + d6 * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7])
        o0, o1, o2, o3 = e0, e1, e2, e3
        # tank surface, floor and wall: inelastic contact (plant._bound)
        if z < p[21]:
            z = p[21]
            surface = True
            w = max(w, 0.0)
        elif z > p[22]:
            z = p[22]
            floor = True
            w = min(w, 0.0)
        rad = math.hypot(x, y)
        rmax = p[20]
        if rad > rmax:
            wall = True
            nx = x / rad
            ny = y / rad
            x = nx * rmax
            y = ny * rmax
            c = math.cos(psi)
            sn = math.sin(psi)
            au = c * nx + sn * ny
            av = -sn * nx + c * ny
            radial = au * u + av * v
            if radial > 0.0:
                mu = 1.0 / p[0]
                mv = 1.0 / p[1]
                kk = radial / (au * au * mu + av * av * mv)
                u = u - mu * au * kk
                v = v - mv * av * kk
        surge_distance_m += dt * u
    return (u, v, w, r, x, y, z, psi), (o0, o1, o2, o3), surface, floor, wall, surge_distance_m
