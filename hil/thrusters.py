"""Thruster allocation and the HCS12 thruster node's setpoint-to-speed law (pure, SI units).

Layout (Section 4, Fig. 1): port and starboard horizontal thrusters at y = -/+ d give surge
and differential yaw; two vertical thrusters share heave.

    T_port = tau_u / 2 + N / (2 d),  T_stbd = tau_u / 2 - N / (2 d),  T_vfwd = T_vaft = tau_w / 2
    tau_u = T_port + T_stbd,  N = d (T_port - T_stbd),  tau_w = T_vfwd + T_vaft
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hil.config import ThrustersConfig

NAMES = ("port", "stbd", "vfwd", "vaft")
DOF_THRUSTERS = {"surge": (0, 1), "yaw": (0, 1), "heave": (2, 3)}


@dataclass(frozen=True)
class Allocation:
    lever_arm_m: float
    thrust_max_N: float  # per thruster, from the 300 W supply (config)
    c_t_nominal: float  # datasheet C_t, N/(rad/s)^2, used by the node
    prop_speed_max_rad_s: float

    @staticmethod
    def from_config(cfg: ThrustersConfig) -> Allocation:
        return Allocation(
            cfg.model.lever_arm_m, cfg.thrust_max_N, cfg.thrust_coefficient_N_s2, cfg.limits.prop_speed_max_rad_s
        )

    def allocate(self, tau_u_N: float, tau_w_N: float, tau_r_N_m: float) -> tuple[float, float, float, float]:
        """Generalised forces -> per-thruster thrust demands (N), before limits."""
        half_diff = tau_r_N_m / (2.0 * self.lever_arm_m)
        return (0.5 * tau_u_N + half_diff, 0.5 * tau_u_N - half_diff, 0.5 * tau_w_N, 0.5 * tau_w_N)

    def limit(self, thrusts: tuple[float, ...]) -> tuple[float, float, float, float]:
        """Clip each thruster to +-thrust_max (the saturation of Section 5.2)."""
        m = self.thrust_max_N
        a, b, c, d = thrusts  # unrolled: this runs at every control period
        return (
            m if a > m else (-m if a < -m else a),
            m if b > m else (-m if b < -m else b),
            m if c > m else (-m if c < -m else c),
            m if d > m else (-m if d < -m else d),
        )

    def forces(self, thrusts: tuple[float, ...]) -> tuple[float, float, float]:
        """Per-thruster thrusts -> (tau_u N, tau_w N, tau_r N m)."""
        tp, ts, tf, ta = thrusts
        return tp + ts, tf + ta, self.lever_arm_m * (tp - ts)

    def saturated(self, thrusts: tuple[float, ...], tol: float = 1e-6) -> tuple[bool, ...]:
        return tuple(abs(t) >= self.thrust_max_N - tol for t in thrusts)

    def speed_setpoint(self, thrust_N: float) -> float:
        """The node's inverse of T = C_t w|w| with its datasheet C_t, limited to w_max (rad/s)."""
        w = math.copysign(math.sqrt(abs(thrust_N) / self.c_t_nominal), thrust_N)
        m = self.prop_speed_max_rad_s
        return m if w > m else (-m if w < -m else w)
