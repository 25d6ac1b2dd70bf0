"""A table widget whose Rich table is rebuilt only when its text changes (thrusters, nodes).

Subclasses name their columns and turn rows into cell texts; this class keeps the last cells,
repaints without a whole-screen relayout while the row count stays the same, and renders
through FastTable with the given varying columns.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rich.table import Table
from textual.reactive import reactive
from textual.widgets import Static

from station.widgets.fast_table import FastTable


class RowTable(Static):
    """The app sets ``rows`` (at its table rate)."""

    TITLE = ""
    COLUMNS: tuple[str, ...] = ()
    LEFT: tuple[str, ...] = ()  # left-justified columns (the others right)
    VARYING: tuple[int, ...] = ()  # columns whose digits change (FastTable placeholders)

    rows: reactive[tuple[Any, ...]] = reactive((), repaint=False)  # watch_rows repaints when the text changed

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)  # type: ignore[arg-type]
        self._cells: tuple | None = None
        self._templates: dict = {}
        self.renders = 0

    def cells(self, rows: Sequence[Any]) -> tuple[tuple[str, ...], ...]:
        raise NotImplementedError

    def shown(self, cells: tuple[tuple[str, ...], ...]) -> Sequence[Sequence[str]]:
        """Cells as displayed (markup added); default: as they are."""
        return cells

    def table(self) -> Table:
        t = Table(expand=True, box=None, pad_edge=False, header_style="bold")
        for col in self.COLUMNS:
            t.add_column(col, justify="left" if col in self.LEFT else "right")
        return t

    def on_mount(self) -> None:
        self.border_title = self.TITLE
        self.watch_rows(self.rows)

    def watch_rows(self, rows: tuple[Any, ...]) -> None:
        cells = self.cells(rows)
        if cells == self._cells:
            return
        # same number of rows = same height: repaint this widget only, no whole-screen relayout
        layout = self._cells is None or len(cells) != len(self._cells)
        self._cells = cells
        self.renders += 1
        if not rows:
            t = self.table()
            t.add_row("[dim]no data[/]", *([""] * (len(self.COLUMNS) - 1)))
            self.update(t, layout=layout)
            return
        self.update(
            FastTable(self.table, self.shown(cells), varying=self.VARYING, cache=self._templates), layout=layout
        )
