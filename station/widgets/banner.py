"""The LINK LOST banner: shown while the link is down (presence lost or telemetry stale)."""
from __future__ import annotations

from textual.reactive import reactive
from textual.widgets import Static

from station.model import LinkView


class LinkBanner(Static):
    view: reactive[LinkView] = reactive(LinkView())

    def watch_view(self, v: LinkView) -> None:
        self.display = not v.up
        if v.ever_up:
            self.update("LINK LOST: no telemetry from the vehicle (commands will not arrive)")
        else:
            self.update("NO LINK: waiting for the vehicle")
