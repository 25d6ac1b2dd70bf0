"""Event log: commands sent and their replies, faults, mode changes (newest at the bottom)."""
from __future__ import annotations

import time

from textual.reactive import reactive
from textual.widgets import RichLog

from station.model import EventLine

SEVERITY_STYLE = {"info": "", "warning": "yellow", "error": "bold red", "debug": "dim"}


class EventLog(RichLog):
    """``lines`` is the model's event list; only new lines (by ``seq``) are written."""

    seq: reactive[int] = reactive(0, repaint=False)  # write() repaints

    def __init__(self, **kwargs: object) -> None:
        super().__init__(markup=True, wrap=False, max_lines=500, **kwargs)  # type: ignore[arg-type]
        self._written = 0
        self._pending: list[EventLine] = []

    def on_mount(self) -> None:
        self.border_title = "Events"

    def show(self, events: list[EventLine], seq: int) -> None:
        new = seq - self._written
        if new <= 0:
            return
        self._pending = events[-new:] if new <= len(events) else events
        self.seq = seq

    def watch_seq(self, seq: int) -> None:
        for e in self._pending:
            stamp = time.strftime("%H:%M:%S", time.gmtime(e.wall_s))
            style = SEVERITY_STYLE.get(e.severity, "")
            text = e.text.replace("[", r"\[")
            self.write(f"[{style}]{stamp} {e.source:>8} {text}[/]" if style else f"{stamp} {e.source:>8} {text}")
        self._pending = []
        self._written = seq
