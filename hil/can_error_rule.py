"""The vehicle's rule for the CAN error states its nodes report (EMCY frames, CANopen style).

A node's CAN controller (drivers/can_errors.py, as the HCS12's MSCAN) reports its fault
confinement with EMCY error codes; the vehicle keeps, per node, on its own clock:

- ``error_active``: nothing reported, or EMCY 0x0000 (error reset);
- ``error_passive``: EMCY 0x8120: a **warning**, the node's data is still used;
- ``bus_off``: EMCY 0x8140 (recovered from bus-off) within the last ``quiet_s``: a warning;
  recovery takes ~2.8 ms, shorter than a control period, so the vehicle learns of a bus-off only
  from this report;
- ``bus_off_fault``: ``bus_off_count`` bus-offs within ``bus_off_window_s``: a **node fault**, with
  that node's safe action (hil/vehicle.py); it ends after ``quiet_s`` without an error-passive or
  bus-off report.

Numbers: configs/can_errors.toml (hil.config.CanErrorRule).  Pure bookkeeping, no I/O.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from drivers.can_errors import EMCY_BUS_OFF_RECOVERED, EMCY_ERROR_PASSIVE, EMCY_ERROR_RESET
from hil.config import CanErrorRule

ERROR_ACTIVE, ERROR_PASSIVE, BUS_OFF, BUS_OFF_FAULT = "error_active", "error_passive", "bus_off", "bus_off_fault"
CAN_STATES = (ERROR_ACTIVE, ERROR_PASSIVE, BUS_OFF, BUS_OFF_FAULT)


@dataclass
class _Node:
    reported: str = ERROR_ACTIVE  # what the last EMCY said
    last_report_s: float | None = None  # last 0x8120 / 0x8140
    bus_offs: deque[float] = field(default_factory=deque)  # times of the recent bus-off reports
    total_bus_offs: int = 0
    fault: bool = False


class CanErrorMonitor:
    """Per-node CAN error state from the EMCY frames received (``report``), judged at ``state``."""

    def __init__(self, rule: CanErrorRule) -> None:
        self.rule = rule
        self._nodes: dict[str, _Node] = {}

    def report(self, node: str, error_code: int, t_s: float) -> None:
        """One EMCY frame of ``node`` received at ``t_s`` (codes other than the CAN ones: ignored)."""
        n = self._nodes.setdefault(node, _Node())
        if error_code == EMCY_ERROR_RESET:
            n.reported = ERROR_ACTIVE
        elif error_code == EMCY_ERROR_PASSIVE:
            n.reported, n.last_report_s = ERROR_PASSIVE, t_s
        elif error_code == EMCY_BUS_OFF_RECOVERED:
            n.reported, n.last_report_s = BUS_OFF, t_s
            n.bus_offs.append(t_s)
            n.total_bus_offs += 1
            while n.bus_offs and t_s - n.bus_offs[0] > self.rule.bus_off_window_s + 1e-9:
                n.bus_offs.popleft()
            if len(n.bus_offs) >= self.rule.bus_off_count:
                n.fault = True

    def state(self, node: str, now_s: float) -> str:
        n = self._nodes.get(node)
        if n is None:
            return ERROR_ACTIVE
        quiet = n.last_report_s is None or now_s - n.last_report_s >= self.rule.quiet_s - 1e-9
        if n.fault:
            if not quiet:
                return BUS_OFF_FAULT
            n.fault = False
            n.bus_offs.clear()
        if n.reported == BUS_OFF:
            return BUS_OFF if not quiet else ERROR_ACTIVE
        return n.reported

    def states(self, nodes: tuple[str, ...], now_s: float) -> dict[str, str]:
        """``state`` of each of ``nodes`` (all error-active while no node has reported an EMCY)."""
        if not self._nodes:
            return dict.fromkeys(nodes, ERROR_ACTIVE)
        return {n: self.state(n, now_s) for n in nodes}

    def bus_offs(self, node: str) -> int:
        """Bus-off recoveries ``node`` reported since the start."""
        n = self._nodes.get(node)
        return n.total_bus_offs if n else 0

    def reason(self, node: str) -> str:
        n = self._nodes.get(node)
        k = len(n.bus_offs) if n else 0
        return f"CAN bus-off {k}x within {self.rule.bus_off_window_s:g} s"
