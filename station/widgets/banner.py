"""The LINK LOST banner: shown while the link is down (presence lost or telemetry stale)."""

from __future__ import annotations

from textual.reactive import reactive
from textual.widgets import Static

from station.model import LinkView


class LinkBanner(Static):
    view: reactive[LinkView] = reactive(LinkView(), repaint=False)  # watch_view repaints what changed

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)  # type: ignore[arg-type]
        self._text: str | None = None

    def watch_view(self, v: LinkView) -> None:
        self.display = not v.up
        text = (
            "LINK LOST: no telemetry from the vehicle (commands will not arrive)"
            if v.ever_up
            else "NO LINK: waiting for the vehicle"
        )
        # the view changes at every redraw (time since telemetry); the text almost never does, and an
        # update (even of a hidden banner) costs a whole-screen layout
        if text != self._text:
            self._text = text
            self.update(text)
