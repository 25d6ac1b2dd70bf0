"""Vehicle plant: surge, sway, heave and yaw body-frame dynamics (eq. 2) and tank kinematics.

Pure functions of (state, input, step) -> new state; no I/O, no clock, nothing mutated in place.
Frames: body (u surge fwd, v sway stbd, w heave down, r yaw rate) and tank (x north, y east,
depth positive down, heading psi). SI units throughout.

    M nu_r' + C(nu_r) nu_r + D(nu_r) nu_r + g = tau                       # eq. 1-2, per DOF
    C(nu) nu = [-m_v v r,  m_u u r,  0,  (m_v - m_u) u v]                   # Fossen 2011, eq. 6.43
    (skew-symmetric: nu . C(nu) nu = 0, so Coriolis does no work; Table 3 as printed differs,
     see docs/paper-readings.md)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from hil.angles import wrap_angle
from hil.config import Conditions, ThrustersConfig, TruthProfile, VehicleConfig


class PlantState(NamedTuple):
    """Body velocities, tank pose (psi unwrapped, rad) and propeller speeds (rad/s)."""

    u: float = 0.0
    v: float = 0.0
    w: float = 0.0
    r: float = 0.0
    x: float = 0.0
    y: float = 0.0
    depth: float = 1.0
    psi: float = 0.0
    omega: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    @property
    def heading_rad(self) -> float:
        return wrap_angle(self.psi)


class Contact(NamedTuple):
    surface: bool = False
    floor: bool = False
    wall: bool = False

    def any(self) -> bool:
        return self.surface or self.floor or self.wall


@dataclass(frozen=True)
class PlantParams:
    """Truth parameters of the simulated vehicle (built from nominal model x truth profile)."""

    m_u: float
    m_v: float
    m_w: float
    i_r: float
    x_u: float
    x_v: float
    x_w: float
    x_r: float
    tether_N_per_m_s: float
    down_force_N: float  # weight minus buoyancy, + pushes down
    current_tank_m_s: tuple[float, float, float]
    c_t: float  # true thrust coefficient N/(rad/s)^2
    k_advance: float  # bilinear advance-speed loss N/((rad/s)(m/s))
    lever_arm_m: float
    speed_tau_s: float
    coriolis_surge_kg: float  # table form coefficients (used only when not skew-symmetric)
    coriolis_yaw_kg: float
    skew: bool
    centre_radius_max_m: float
    depth_min_m: float
    depth_max_m: float

    @staticmethod
    def build(
        vehicle: VehicleConfig, truth: TruthProfile, thrusters: ThrustersConfig, conditions: Conditions | None = None
    ) -> PlantParams:
        n, rb = vehicle.nominal, vehicle.rigid_body
        am, dr = truth.added_mass_scale, truth.drag_scale

        def mass(total: float, rigid: float, scale: float) -> float:
            return rigid + scale * (total - rigid)  # added mass = total - rigid body

        cond = conditions or Conditions()
        net_buoy = truth.net_buoyancy_N + cond.extra_net_buoyancy_N
        current = cond.current_m_s if cond.current_m_s is not None else truth.current_m_s
        c_t_nom = thrusters.thrust_coefficient_N_s2
        w_max = thrusters.limits.prop_speed_max_rad_s
        half_len = 0.5 * rb.length_m
        return PlantParams(
            m_u=mass(n.surge_mass_kg, rb.dry_mass_kg, am.surge),
            m_v=mass(n.sway_mass_kg, rb.dry_mass_kg, am.sway),
            m_w=mass(n.heave_mass_kg, rb.dry_mass_kg, am.heave),
            i_r=mass(n.yaw_inertia_kg_m2, rb.yaw_inertia_rigid_kg_m2, am.yaw),
            x_u=n.surge_drag_N_per_m2_s2 * dr.surge,
            x_v=n.sway_drag_N_per_m2_s2 * dr.sway,
            x_w=n.heave_drag_N_per_m2_s2 * dr.heave,
            x_r=n.yaw_drag_N_m_per_rad2_s2 * dr.yaw,
            tether_N_per_m_s=truth.tether_drag_N_per_m_s,
            down_force_N=-(n.net_buoyancy_N + net_buoy),
            current_tank_m_s=tuple(float(c) for c in current),  # type: ignore[arg-type]
            c_t=c_t_nom * truth.thrust_coefficient_scale,
            k_advance=truth.advance_speed_loss * c_t_nom * w_max,
            lever_arm_m=thrusters.model.lever_arm_m,
            speed_tau_s=thrusters.model.speed_loop_time_constant_s,
            coriolis_surge_kg=n.surge_coriolis_kg,
            coriolis_yaw_kg=n.yaw_coriolis_kg,
            skew=truth.skew_symmetric_coriolis,
            centre_radius_max_m=vehicle.tank.radius_m - half_len,  # configs/vehicle.toml [tank]
            depth_min_m=0.5 * rb.height_m,
            depth_max_m=vehicle.tank.depth_m - 0.5 * rb.height_m,
        )


def coriolis(p: PlantParams, u: float, v: float, w: float, r: float) -> tuple[float, float, float, float]:
    """C(nu) nu for (surge, sway, heave, yaw), N and N m (Fossen's skew-symmetric form)."""
    if p.skew:
        return (-p.m_v * v * r, p.m_u * u * r, 0.0, (p.m_v - p.m_u) * u * v)
    # Table 3 as printed (not energy-conserving; kept only for comparison)
    return (-p.coriolis_surge_kg * v * r, p.m_u * u * r, 0.0, p.coriolis_yaw_kg * u * v)


def thrust_N(p: PlantParams, omega: float, advance_m_s: float) -> float:
    """Bilinear thruster: T = C_t w|w| - k |w| V_a (N); Blanke et al. 2000."""
    return p.c_t * omega * abs(omega) - p.k_advance * abs(omega) * advance_m_s


def body_forces(
    p: PlantParams, u: float, w: float, r: float, omega: tuple[float, float, float, float]
) -> tuple[float, float, float, tuple[float, ...]]:
    """(tau_u N, tau_w N, tau_r N m, per-thruster thrusts) from propeller speeds.

    Port thruster at y = -d, starboard at y = +d: axial inflow u + r d / u - r d,
    yaw moment N = d (T_port - T_stbd). Vertical thrusters push along +z (down).
    """
    d = p.lever_arm_m
    tp = thrust_N(p, omega[0], u + r * d)
    ts = thrust_N(p, omega[1], u - r * d)
    tf = thrust_N(p, omega[2], w)
    ta = thrust_N(p, omega[3], w)
    return tp + ts, tf + ta, d * (tp - ts), (tp, ts, tf, ta)


def _omega_at(om0: tuple[float, ...], om_cmd: tuple[float, ...], decay: float) -> tuple[float, float, float, float]:
    return tuple(c + (o - c) * decay for o, c in zip(om0, om_cmd))  # type: ignore[return-value]


def derivatives(p: PlantParams, s: tuple[float, ...], omega: tuple[float, float, float, float]) -> tuple[float, ...]:
    """d/dt of (u, v, w, r, x, y, depth, psi) for given propeller speeds (eq. 2 + kinematics)."""
    u, v, w, r, _x, _y, _z, psi = s
    c, sn = math.cos(psi), math.sin(psi)
    cn, ce, cd = p.current_tank_m_s
    # relative velocity nu_r = nu - nu_c (current rotated into the body frame)
    ur = u - (c * cn + sn * ce)
    vr = v - (-sn * cn + c * ce)
    wr = w - cd
    tau_u, tau_w, tau_r, _ = body_forces(p, ur, wr, r, omega)
    cu, cv, _cw, cr = coriolis(p, ur, vr, wr, r)
    k = p.tether_N_per_m_s
    du = (tau_u - cu - p.x_u * abs(ur) * ur - k * ur) / p.m_u
    dv = (-cv - p.x_v * abs(vr) * vr - k * vr) / p.m_v
    dw = (tau_w - p.x_w * abs(wr) * wr - k * wr + p.down_force_N) / p.m_w
    dr = (tau_r - cr - p.x_r * abs(r) * r) / p.i_r
    return (du, dv, dw, dr, c * u - sn * v, sn * u + c * v, w, r)


def _bound(p: PlantParams, s: list[float]) -> Contact:
    """Tank surface, floor and wall: inelastic contact, reported (not silently clipped)."""
    u, v, w, r, x, y, z, psi = s
    surface = floor = wall = False
    if z < p.depth_min_m:
        z, surface = p.depth_min_m, True
        w = max(w, 0.0)
    elif z > p.depth_max_m:
        z, floor = p.depth_max_m, True
        w = min(w, 0.0)
    rad = math.hypot(x, y)
    if rad > p.centre_radius_max_m:
        wall = True
        nx, ny = x / rad, y / rad
        x, y = nx * p.centre_radius_max_m, ny * p.centre_radius_max_m
        c, sn = math.cos(psi), math.sin(psi)
        # wall normal in the body frame; radial tank speed = a . (u, v)
        au, av = c * nx + sn * ny, -sn * nx + c * ny
        radial = au * u + av * v
        if radial > 0.0:
            # inelastic impact: the impulse along the normal removes the radial speed with the
            # M-orthogonal projection nu' = nu - M^-1 a (a.nu) / (a^T M^-1 a), which never adds
            # kinetic energy when m_u != m_v (a plain tank-frame projection would)
            mu, mv = 1.0 / p.m_u, 1.0 / p.m_v
            k = radial / (au * au * mu + av * av * mv)
            u, v = u - mu * au * k, v - mv * av * k
    s[:] = (u, v, w, r, x, y, z, psi)
    return Contact(surface, floor, wall)


def step(
    p: PlantParams, state: PlantState, omega_cmd: tuple[float, float, float, float], dt: float
) -> tuple[PlantState, Contact]:
    """Advance one fixed step dt (s) with RK4; propeller speeds follow their first-order loop exactly.

    omega_cmd: propeller-speed setpoints the thruster nodes hold over the step (rad/s).
    """
    om0 = state.omega
    s0 = state[:8]
    a = math.exp(-0.5 * dt / p.speed_tau_s)
    om_mid = _omega_at(om0, omega_cmd, a)
    om_end = _omega_at(om0, omega_cmd, a * a)
    k1 = derivatives(p, s0, om0)
    h = 0.5 * dt
    k2 = derivatives(p, tuple(si + h * ki for si, ki in zip(s0, k1)), om_mid)
    k3 = derivatives(p, tuple(si + h * ki for si, ki in zip(s0, k2)), om_mid)
    k4 = derivatives(p, tuple(si + dt * ki for si, ki in zip(s0, k3)), om_end)
    d6 = dt / 6.0
    s1 = [si + d6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4) for si, a1, a2, a3, a4 in zip(s0, k1, k2, k3, k4)]
    contact = _bound(p, s1)
    u, v, w, r, x, y, depth, psi = s1
    return PlantState(u, v, w, r, x, y, depth, psi, om_end), contact


def kinetic_energy_J(p: PlantParams, s: PlantState) -> float:
    """0.5 nu^T M nu (J), for the coast-down property."""
    return 0.5 * (p.m_u * s.u**2 + p.m_v * s.v**2 + p.m_w * s.w**2 + p.i_r * s.r**2)
