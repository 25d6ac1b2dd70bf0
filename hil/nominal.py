"""The nominal single-DOF model of eq. 3 (Table 3), as the SM controller and eq. 16 use it.

a_i = f_i(xi) + g_i tau_i,   f_i = -(c_i + X_i |v_i| v_i + g_i(eta)) / m_i,   g_i = 1 / m_i
"""

from __future__ import annotations

from dataclasses import dataclass

from hil.config import NominalModel


@dataclass(frozen=True)
class NominalDof:
    dof: str
    mass: float  # kg or kg m^2
    drag: float  # N/(m/s)^2 or N m/(rad/s)^2
    coriolis: float  # Table 3 coefficient (magnitude)
    buoyancy_N: float

    @property
    def g(self) -> float:
        return 1.0 / self.mass

    def f(self, xi: tuple[float, float, float, float]) -> float:
        """f_i(xi) of eq. 3 for xi = (u, v, w, r)."""
        u, v, w, r = xi
        if self.dof == "surge":
            c = -self.coriolis * v * r  # Table 3: 226 v r (sign per Fossen, readings)
            vel = u
        elif self.dof == "yaw":
            c = self.coriolis * u * v  # Table 3: 133.5 u v
            vel = r
        else:
            c = 0.0
            vel = w
        # g(eta) on the left of eq. 2: net buoyancy (+ up) resists +z (down)
        return -(c + self.drag * abs(vel) * vel + self.buoyancy_N * (self.dof == "heave")) / self.mass


def nominal_dof(n: NominalModel, dof: str) -> NominalDof:
    if dof == "surge":
        return NominalDof(dof, n.surge_mass_kg, n.surge_drag_N_per_m2_s2, n.surge_coriolis_kg, 0.0)
    if dof == "heave":
        return NominalDof(dof, n.heave_mass_kg, n.heave_drag_N_per_m2_s2, 0.0, n.net_buoyancy_N)
    if dof == "yaw":
        return NominalDof(dof, n.yaw_inertia_kg_m2, n.yaw_drag_N_m_per_rad2_s2, n.yaw_coriolis_kg, 0.0)
    raise ValueError(f"unknown DOF '{dof}'")


def pi_gains_from_sliding(lam: float, eta: float, B: float, g: float) -> tuple[float, float]:
    """eq. 16 with B as the boundary-layer slope (1/b): K_p = (lambda + eta B)/g, K_i = lambda eta B / g."""
    return (lam + eta * B) / g, lam * eta * B / g
