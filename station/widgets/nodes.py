"""CAN nodes: heartbeat age and state, colour-coded ok / stale / lost / fault."""
from __future__ import annotations

from rich.table import Table
from textual.reactive import reactive
from textual.widgets import Static

from station.model import NodeRow

STATE_STYLE = {"ok": "green", "stale": "yellow", "lost": "bold red", "fault": "bold white on red"}


class NodesTable(Static):
    rows: reactive[tuple[NodeRow, ...]] = reactive(())

    def on_mount(self) -> None:
        self.border_title = "Nodes"
        self.watch_rows(self.rows)

    def watch_rows(self, rows: tuple[NodeRow, ...]) -> None:
        t = Table(expand=True, box=None, pad_edge=False, header_style="bold")
        for col in ("node", "id", "state", "hb age s", "bad"):
            t.add_column(col, justify="left" if col in ("node", "state") else "right")
        for r in rows:
            style = STATE_STYLE.get(r.state, "magenta")
            t.add_row(r.name, f"0x{r.node_id:02x}", f"[{style}]{r.state}[/]", f"{r.heartbeat_age_s:5.2f}",
                      str(r.bad_frames))
        if not rows:
            t.add_row("[dim]no data[/]", "", "", "", "")
        self.update(t)
