"""Thrusters: demanded vs measured propeller speed, commanded thrust, saturation and fault bits."""
from __future__ import annotations

from typing import Sequence

from station.model import ThrusterRow
from station.widgets.row_table import RowTable


class ThrustersTable(RowTable):
    """Thrusters; rebuilt only when its text changes."""

    TITLE = "Thrusters"
    COLUMNS = ("name", "demand rad/s", "meas rad/s", "cmd N", "sat", "faults")
    LEFT = ("name",)
    VARYING = (1, 2, 3)

    def cells(self, rows: Sequence[ThrusterRow]) -> tuple[tuple[str, ...], ...]:
        return tuple((r.name, f"{r.setpoint_rad_s:+7.1f}", f"{r.speed_rad_s:+7.1f}", f"{r.thrust_N:+6.2f}",
                      "[b yellow]SAT[/]" if r.saturated else "-",
                      f"[b red]0x{r.fault_bits:02x}[/]" if r.fault_bits else "-") for r in rows)
