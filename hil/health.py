"""Node health as the vehicle sees it (CANopen heartbeat consumer), on whatever clock it is given.

A node is `stale` after `stale_periods` missed heartbeat/data periods and `lost` after `lost_s`
without any frame; `fault` when its status or EMCY frame reports a fault, or (sensors) when its
data is delayed (step stamp older than `max_delay_s`) or stuck (`stuck_samples` identical frames
from a noisy sensor). Pure bookkeeping.
"""

from __future__ import annotations

from dataclasses import dataclass

SENSOR_NODES = ("gyro", "hmr3000", "pressure", "dvl")
THRUSTER_NODES = ("thruster_port", "thruster_stbd", "thruster_vfwd", "thruster_vaft")


@dataclass(frozen=True)
class HealthConfig:
    stale_periods: float = 3.0
    lost_s: float = 1.0
    # delayed data: a sensor's newest frame carries the SYNC step it was sampled at; older than this
    # at the control step it is used for -> `fault` (healthy: 0 in lockstep, <= 1 period in real time)
    max_delay_s: float = 0.25
    # stuck data: this many consecutive frames with every signal identical, from a node whose every
    # signal carries >= 1 count of white noise (Table 2: noise std = precision = one DBC count), so a
    # healthy repeat of that length has probability ~1e-10 -> `fault`
    stuck_samples: int = 8
    stuck_nodes: tuple[str, ...] = ("gyro", "hmr3000", "dvl")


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

    horizontal: str = "control"  # control | zero
    vertical: str = "control"  # control | zero
    reason: str = ""

    @property
    def degraded(self) -> bool:
        return self.horizontal != "control" or self.vertical != "control"


def safe_action(states: dict[str, str], why: dict[str, str] | None = None) -> SafeState:
    """Stale sensor: hold its last valid value (bounded by `lost_s`). Lost horizontal sensor
    (gyro, HMR3000, DVL): zero horizontal thrust, keep holding depth. Lost pressure node:
    depth is unknown, so zero vertical thrust too (the vehicle is trimmed neutral). A sensor in
    `fault` (its data stuck or delayed, `why` says which) is not trusted either: the same action
    as lost."""
    lost = [n for n in SENSOR_NODES if states.get(n) == "lost"]
    bad = [n for n in SENSOR_NODES if states.get(n) == "fault"]
    s = SafeState()
    if not lost and not bad:  # every sensor usable: control on both axes
        return s
    if any(n in lost or n in bad for n in ("gyro", "hmr3000", "dvl")):
        s.horizontal = "zero"
    if "pressure" in lost or "pressure" in bad:
        s.vertical = "zero"
    parts = []
    if lost:
        parts.append("lost: " + ", ".join(lost))
    if bad:
        parts.append("fault: " + ", ".join(f"{n} ({(why or {}).get(n, 'fault')})" for n in bad))
    s.reason = "; ".join(parts)
    return s
