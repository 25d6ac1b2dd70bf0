"""CAN nodes: heartbeat age and state, colour-coded ok / stale / lost / fault, and the node's CAN
error state when it is not error-active (error-passive, bus-off, repeated bus-off), as the vehicle
judged it from the node's EMCY frames (hil/can_error_rule.py; the station learns it from telemetry)."""

from __future__ import annotations

from collections.abc import Sequence

from station.model import NodeRow
from station.widgets.row_table import RowTable

STATE_STYLE = {"ok": "green", "stale": "yellow", "lost": "bold red", "fault": "bold white on red"}
#: CAN error states shown after the node state (error-active shows nothing: the common case).
CAN_TEXT = {"error_passive": "passive", "bus_off": "bus-off", "bus_off_fault": "BUS-OFF"}
CAN_STYLE = {"passive": "yellow", "bus-off": "bold yellow", "BUS-OFF": "bold white on red"}


def state_text(state: str, can_state: str, bus_offs: int) -> str:
    """``ok``, or ``ok passive`` / ``ok bus-off 1`` / ``fault BUS-OFF 2`` (bus-offs counted)."""
    can = CAN_TEXT.get(can_state)
    if can is None:
        return state
    return f"{state} {can}" + (f" {bus_offs}" if can_state.startswith("bus_off") else "")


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
        return tuple(
            (
                r.name,
                f"0x{r.node_id:02x}",
                state_text(r.state, r.can_state, r.bus_offs),
                age_text(r.heartbeat_age_s),
                str(r.bad_frames),
            )
            for r in rows
        )

    def shown(self, cells):
        out = []
        for name, node_id, text, age, bad in cells:
            state, _, can = text.partition(" ")
            styled = f"[{STATE_STYLE.get(state, 'magenta')}]{state}[/]"
            if can:
                word = can.split(" ")[0]
                styled += f" [{CAN_STYLE.get(word, 'magenta')}]{can}[/]"
            out.append((name, node_id, styled, age, bad))
        return out
