"""Node health as the vehicle sees it (CANopen heartbeat consumer), on whatever clock it is given.

A node is `stale` after `stale_periods` missed heartbeat/data periods and `lost` after `lost_s`
without any frame; `fault` when its status or EMCY frame reports a fault. Pure bookkeeping.
"""
from __future__ import annotations

from dataclasses import dataclass

SENSOR_NODES = ("gyro", "hmr3000", "pressure", "dvl")
THRUSTER_NODES = ("thruster_port", "thruster_stbd", "thruster_vfwd", "thruster_vaft")


@dataclass(frozen=True)
class HealthConfig:
    stale_periods: float = 3.0
    lost_s: float = 1.0


def node_state(now_s: float, last_s: float | None, period_s: float, faulted: bool, cfg: HealthConfig) -> str:
    if last_s is None:
        return "lost"
    age = now_s - last_s
    if age > cfg.lost_s + 1e-9:
        return "lost"
    if age > cfg.stale_periods * period_s + 1e-9:
        return "stale"
    return "fault" if faulted else "ok"


@dataclass
class SafeState:
    """The documented safe behaviour (docs/can.md, 'Vehicle on stale or lost data')."""

    horizontal: str = "control"     # control | zero
    vertical: str = "control"       # control | zero
    reason: str = ""

    @property
    def degraded(self) -> bool:
        return self.horizontal != "control" or self.vertical != "control"


def safe_action(states: dict[str, str]) -> SafeState:
    """Stale sensor: hold its last valid value (bounded by `lost_s`). Lost horizontal sensor
    (gyro, HMR3000, DVL): zero horizontal thrust, keep holding depth. Lost pressure node:
    depth is unknown, so zero vertical thrust too (the vehicle is trimmed neutral)."""
    lost = [n for n in SENSOR_NODES if states.get(n) == "lost"]
    s = SafeState()
    if any(n in lost for n in ("gyro", "hmr3000", "dvl")):
        s.horizontal = "zero"
    if "pressure" in lost:
        s.vertical = "zero"
    if lost:
        s.reason = "lost: " + ", ".join(lost)
    return s
