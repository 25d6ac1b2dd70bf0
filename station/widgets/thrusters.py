"""Thrusters: demanded vs measured propeller speed, commanded thrust, saturation and fault bits."""
from __future__ import annotations

from rich.table import Table
from textual.reactive import reactive
from textual.widgets import Static

from station.model import ThrusterRow
from station.widgets.fast_table import FastTable


class ThrustersTable(Static):
    """The app sets ``rows`` (at its table rate); the Rich table is rebuilt only when its text changes."""

    rows: reactive[tuple[ThrusterRow, ...]] = reactive((), repaint=False)  # watch_rows repaints when the text changed

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)  # type: ignore[arg-type]
        self._cells: tuple | None = None
        self._templates: dict = {}
        self.renders = 0

    def on_mount(self) -> None:
        self.border_title = "Thrusters"
        self.watch_rows(self.rows)

    def watch_rows(self, rows: tuple[ThrusterRow, ...]) -> None:
        cells = tuple((r.name, f"{r.setpoint_rad_s:+7.1f}", f"{r.speed_rad_s:+7.1f}", f"{r.thrust_N:+6.2f}",
                       "[b yellow]SAT[/]" if r.saturated else "-",
                       f"[b red]0x{r.fault_bits:02x}[/]" if r.fault_bits else "-") for r in rows)
        if cells == self._cells:
            return
        # same number of rows = same height: repaint this widget only, no whole-screen relayout
        layout = self._cells is None or len(cells) != len(self._cells)
        self._cells = cells
        self.renders += 1
        if not rows:
            t = _table()
            t.add_row("[dim]no data[/]", "", "", "", "", "")
            self.update(t, layout=layout)
            return
        self.update(FastTable(_table, cells, varying=(1, 2, 3), cache=self._templates), layout=layout)


def _table() -> Table:
    t = Table(expand=True, box=None, pad_edge=False, header_style="bold")
    for col in ("name", "demand rad/s", "meas rad/s", "cmd N", "sat", "faults"):
        t.add_column(col, justify="left" if col == "name" else "right")
    return t
