"""The vehicle's kinematic controller: sensor values in, thruster setpoints out (no I/O).

This is what runs on the vehicle's CPU, in-process, in lockstep and in real time alike. It knows
the nominal model and the thruster limits, never the plant. Per DOF (Section 4.2):
    surge:  v = DVL surge,        x = Euler integral of v (Section 5.1)
    heave:  x = pressure depth,   v = the pressure node's heave velocity
    yaw:    v = gyro yaw rate,    x = HMR3000 heading unwrapped (position references)
                                      or Euler integral of the gyro (velocity references)
Fuzzy inputs xi = (DVL surge, DVL sway, heave velocity, gyro yaw rate).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hil.angles import wrap_angle
from hil.config import DOFS, ControllersConfig, NominalModel, ReferenceSpec
from hil.controllers import DofOutput
from hil.controllers.context import ControllerContext
from hil.dof import DofChannel
from hil.reference import ReferencePoint
from hil.thrusters import Allocation


@dataclass(slots=True)
class SensorValues:
    """Latest decoded sensor readings (SI, body frame; heading in [0, 2pi))."""

    yaw_rate_rad_s: float = 0.0
    heading_rad: float = 0.0
    depth_m: float = 0.0
    heave_velocity_m_s: float = 0.0
    surge_m_s: float = 0.0
    sway_m_s: float = 0.0
    dvl_heave_m_s: float = 0.0


@dataclass(slots=True)
class ControlStep:
    """Everything the vehicle decided at one control instant (for telemetry and metrics)."""

    t_s: float
    setpoints_N: tuple[float, float, float, float]  # after limits: what goes on the bus
    demand_N: tuple[float, float, float, float]  # before limits
    tau_si: dict[str, float] = field(default_factory=dict)
    outputs: dict[str, DofOutput] = field(default_factory=dict)
    refs: dict[str, ReferencePoint] = field(default_factory=dict)
    positions: dict[str, float] = field(default_factory=dict)
    velocities: dict[str, float] = field(default_factory=dict)


class Autopilot:
    def __init__(
        self,
        cfg: ControllersConfig,
        nominal: NominalModel,
        allocation: Allocation,
        controllers: dict[str, str],
        references: dict[str, ReferenceSpec],
        initial: SensorValues,
    ):
        self.cfg = cfg
        self.alloc = allocation
        self.dt = cfg.control_period_s
        ctx = ControllerContext(cfg, nominal, allocation.lever_arm_m)
        self._heading_unwrapped = initial.heading_rad
        self._heading_last = initial.heading_rad
        self._integrated_surge = 0.0  # Euler integrals of DVL surge and gyro yaw rate
        self._integrated_yaw = 0.0
        init_pos = {
            "surge": 0.0,
            "heave": initial.depth_m,
            "yaw": initial.heading_rad if references["yaw"].kind == "position" else 0.0,
        }
        self.channels = {
            d: DofChannel(d, ctx, controllers[d], references[d], init_pos[d], angular=(d == "yaw")) for d in DOFS
        }

    def step(self, t_s: float, s: SensorValues) -> ControlStep:
        # measurements (module docstring)
        dt = self.dt
        self._heading_unwrapped += wrap_angle(s.heading_rad - self._heading_last)
        self._heading_last = s.heading_rad
        surge_v, heave_v, yaw_v = s.surge_m_s, s.heave_velocity_m_s, s.yaw_rate_rad_s
        self._integrated_surge += dt * surge_v
        self._integrated_yaw += dt * yaw_v
        channels = self.channels
        ch_surge, ch_heave, ch_yaw = channels["surge"], channels["heave"], channels["yaw"]
        surge_x, heave_x = self._integrated_surge, s.depth_m
        yaw_x = self._heading_unwrapped if ch_yaw.position_from_heading else self._integrated_yaw
        xi = (surge_v, s.sway_m_s, heave_v, yaw_v)
        alloc = self.alloc
        tmax = alloc.thrust_max_N
        # heave has its own pair; surge first, yaw gets the horizontal headroom left by surge
        tau_h, out_h, ref_h = ch_heave.update(t_s, heave_x, heave_v, xi, 2.0 * tmax)
        tau_s, out_s, ref_s = ch_surge.update(t_s, surge_x, surge_v, xi, 2.0 * tmax)
        half_u = min(abs(tau_s) * 0.5, tmax)
        tau_y, out_y, ref_y = ch_yaw.update(t_s, yaw_x, yaw_v, xi, 2.0 * alloc.lever_arm_m * (tmax - half_u))
        demand = alloc.allocate(tau_s, tau_h, tau_y)
        setpoints = alloc.limit(demand)
        return ControlStep(
            t_s,
            setpoints,
            demand,
            {"heave": tau_h, "surge": tau_s, "yaw": tau_y},
            {"heave": out_h, "surge": out_s, "yaw": out_y},
            {"heave": ref_h, "surge": ref_s, "yaw": ref_y},
            {"surge": surge_x, "heave": heave_x, "yaw": yaw_x},
            {"surge": surge_v, "heave": heave_v, "yaw": yaw_v},
        )

    def select(self, dof: str, controller: str) -> None:
        self.channels[dof].select(controller)
