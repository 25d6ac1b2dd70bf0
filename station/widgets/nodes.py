"""CAN nodes: heartbeat age and state, colour-coded ok / stale / lost / fault."""
from __future__ import annotations

from rich.table import Table
from textual.reactive import reactive
from textual.widgets import Static

from station.model import NodeRow
from station.widgets.fast_table import FastTable

STATE_STYLE = {"ok": "green", "stale": "yellow", "lost": "bold red", "fault": "bold white on red"}
#: Heartbeat ages are shown rounded to this step (s): the vehicle's ages change at every sample, and
#: a table whose text did not change is not rebuilt (the states carry the news, never rounded).
AGE_STEP_S = 0.05


def age_text(age_s: float) -> str:
    return f"{round(age_s / AGE_STEP_S) * AGE_STEP_S:5.2f}"


class NodesTable(Static):
    """The app sets ``rows`` (at its table rate); the Rich table is rebuilt only when its text changes."""

    rows: reactive[tuple[NodeRow, ...]] = reactive((), repaint=False)  # watch_rows repaints when the text changed

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)  # type: ignore[arg-type]
        self._cells: tuple | None = None
        self._templates: dict = {}
        self.renders = 0

    def on_mount(self) -> None:
        self.border_title = "Nodes"
        self.watch_rows(self.rows)

    def watch_rows(self, rows: tuple[NodeRow, ...]) -> None:
        cells = tuple((r.name, f"0x{r.node_id:02x}", r.state, age_text(r.heartbeat_age_s), str(r.bad_frames))
                      for r in rows)
        if cells == self._cells:
            return
        # same number of rows = same height: repaint this widget only, no whole-screen relayout
        layout = self._cells is None or len(cells) != len(self._cells)
        self._cells = cells
        self.renders += 1
        if not rows:
            t = _table()
            t.add_row("[dim]no data[/]", "", "", "", "")
            self.update(t, layout=layout)
            return
        shown = [(name, node_id, f"[{STATE_STYLE.get(state, 'magenta')}]{state}[/]", age, bad)
                 for name, node_id, state, age, bad in cells]
        self.update(FastTable(_table, shown, varying=(3,), cache=self._templates), layout=layout)


def _table() -> Table:
    t = Table(expand=True, box=None, pad_edge=False, header_style="bold")
    for col in ("node", "id", "state", "hb age s", "bad"):
        t.add_column(col, justify="left" if col in ("node", "state") else "right")
    return t
