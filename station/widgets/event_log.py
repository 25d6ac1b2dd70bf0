"""Event log: commands sent and their replies, faults, mode changes (newest at the bottom).

It follows the newest line (no animation: a reply written while an animated scroll is under way
was left below the visible rows) unless the operator has scrolled back; scrolling to the
end again resumes following."""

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

    @property
    def following(self) -> bool:
        """At the newest line (or nothing to scroll): new lines keep it there."""
        return self.max_scroll_y == 0 or self.scroll_offset.y >= self.max_scroll_y

    def newest_visible(self) -> bool:
        """Is the newest written line inside the visible rows?"""
        return self.scroll_offset.y + self.scrollable_content_region.height >= len(self.lines)

    def visible_text(self) -> list[str]:
        """The text of the written lines inside the visible rows, top to bottom."""
        top = int(self.scroll_offset.y)
        return [s.text for s in self.lines[top : top + self.scrollable_content_region.height]]

    def watch_seq(self, seq: int) -> None:
        follow = self.following
        for e in self._pending:
            stamp = time.strftime("%H:%M:%S", time.gmtime(e.wall_s))
            style = SEVERITY_STYLE.get(e.severity, "")
            text = e.text.replace("[", r"\[")
            self.write(
                f"[{style}]{stamp} {e.source:>8} {text}[/]" if style else f"{stamp} {e.source:>8} {text}",
                scroll_end=False,
            )
        if follow:
            self.scroll_end(animate=False, immediate=False, x_axis=False)
        self._pending = []
        self._written = seq
