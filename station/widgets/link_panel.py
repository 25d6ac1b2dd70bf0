"""The link: up/down, round-trip time, missed control steps and time since the last telemetry."""

from __future__ import annotations

import math

from textual.reactive import reactive
from textual.widgets import Static

from station.model import LinkView


def _num(v: float, spec: str) -> str:
    return "-" if math.isnan(v) else format(v, spec)


class LinkPanel(Static):
    view: reactive[LinkView] = reactive(LinkView(), repaint=False)  # watch_view repaints what changed

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)  # type: ignore[arg-type]
        self._text: str | None = None

    def on_mount(self) -> None:
        self.border_title = "Link"
        self.watch_view(self.view)

    def watch_view(self, v: LinkView) -> None:
        self.set_class(not v.up, "-down")
        state = "[b green]UP[/]" if v.up else "[b red]DOWN[/]"
        gaps = "-" if math.isnan(v.missed_step_fraction) else f"{100 * v.missed_step_fraction:.1f} %"
        text = (
            f"{state}  presence {'yes' if v.present else 'no'}\n"
            f"rtt {_num(v.rtt_ms, '.1f')} ms  gaps {gaps}\n"
            f"last telemetry {_num(v.since_telemetry_s, '.2f')} s ago\n"
            f"[dim]{v.endpoint}[/]"
        )
        if text != self._text:
            # the height is fixed by the layout (station.tcss): no relayout, only this widget repaints
            self.update(text, layout=self._text is None)
            self._text = text
