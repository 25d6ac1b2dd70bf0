"""Thrusters: demanded vs measured propeller speed, commanded thrust, saturation and fault bits."""
from __future__ import annotations

from rich.table import Table
from textual.reactive import reactive
from textual.widgets import Static

from station.model import ThrusterRow


class ThrustersTable(Static):
    rows: reactive[tuple[ThrusterRow, ...]] = reactive(())

    def on_mount(self) -> None:
        self.border_title = "Thrusters"
        self.watch_rows(self.rows)

    def watch_rows(self, rows: tuple[ThrusterRow, ...]) -> None:
        t = Table(expand=True, box=None, pad_edge=False, header_style="bold")
        for col in ("name", "demand rad/s", "meas rad/s", "cmd N", "sat", "faults"):
            t.add_column(col, justify="left" if col == "name" else "right")
        for r in rows:
            t.add_row(r.name, f"{r.setpoint_rad_s:+7.1f}", f"{r.speed_rad_s:+7.1f}", f"{r.thrust_N:+6.2f}",
                      "[b yellow]SAT[/]" if r.saturated else "-",
                      f"[b red]0x{r.fault_bits:02x}[/]" if r.fault_bits else "-")
        if not rows:
            t.add_row("[dim]no data[/]", "", "", "", "", "")
        self.update(t)
