"""CAN nodes: heartbeat age and state, colour-coded ok / stale / lost / fault."""
from __future__ import annotations

from collections.abc import Sequence

from station.model import NodeRow
from station.widgets.row_table import RowTable

STATE_STYLE = {"ok": "green", "stale": "yellow", "lost": "bold red", "fault": "bold white on red"}
#: Heartbeat ages are shown rounded to this step (s): the vehicle's ages change at every sample, and
#: a table whose text did not change is not rebuilt (the states carry the news, never rounded).
AGE_STEP_S = 0.05


def age_text(age_s: float) -> str:
    return f"{round(age_s / AGE_STEP_S) * AGE_STEP_S:5.2f}"


class NodesTable(RowTable):
    """Nodes with heartbeat age and state; rebuilt only when its text changes."""

    TITLE = "Nodes"
    COLUMNS = ("node", "id", "state", "hb age s", "bad")
    LEFT = ("node", "state")
    VARYING = (3,)

    def cells(self, rows: Sequence[NodeRow]) -> tuple[tuple[str, ...], ...]:
        return tuple((r.name, f"0x{r.node_id:02x}", r.state, age_text(r.heartbeat_age_s), str(r.bad_frames))
                     for r in rows)

    def shown(self, cells):
        return [(name, node_id, f"[{STATE_STYLE.get(state, 'magenta')}]{state}[/]", age, bad)
                for name, node_id, state, age, bad in cells]
