"""Thrusters: commanded thrust and saturation (this control step), and the thruster node's last
status (demanded and measured propeller speed, fault bits), which answers the command of the step
before: the two are one control period apart and the headers say whose each column is."""

from __future__ import annotations

from collections.abc import Sequence

from station.model import ThrusterRow
from station.widgets.row_table import RowTable


class ThrustersTable(RowTable):
    """Thrusters; rebuilt only when its text changes."""

    TITLE = "Thrusters"
    COLUMNS = ("name", "cmd N", "sat", "node: demand rad/s", "meas rad/s", "faults")
    LEFT = ("name",)
    VARYING = (1, 3, 4)

    def cells(self, rows: Sequence[ThrusterRow]) -> tuple[tuple[str, ...], ...]:
        return tuple(
            (
                r.name,
                f"{r.thrust_N:+6.2f}",
                "[b yellow]SAT[/]" if r.saturated else "-",
                f"{r.setpoint_rad_s:+7.1f}",
                f"{r.speed_rad_s:+7.1f}",
                f"[b red]0x{r.fault_bits:02x}[/]" if r.fault_bits else "-",
            )
            for r in rows
        )
