"""Mode (disarmed / armed / failsafe), scenario with its progress, and recording status."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.containers import Vertical
from textual.reactive import reactive
from textual.widgets import ProgressBar, Static

from station.model import ModeView

#: Scenario progress shown in steps of 0.5 % (finer than the bar's half cells): a 60 s scenario at
#: 50 Hz would otherwise repaint the bar at every redraw for no visible change.
PROGRESS_STEP = 0.005


class ModePanel(Vertical):
    view: reactive[ModeView] = reactive(ModeView(), repaint=False)  # watch_view updates what changed

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)  # type: ignore[arg-type]
        self._shown: tuple | None = None

    def compose(self) -> ComposeResult:
        yield Static(id="mode-text")
        yield ProgressBar(total=1.0, show_eta=False, id="scenario-progress")
        yield Static(id="recording-text")

    def on_mount(self) -> None:
        self.border_title = "Mode"
        self._w_text = self.query_one("#mode-text", Static)
        self._w_bar = self.query_one(ProgressBar)
        self._w_rec = self.query_one("#recording-text", Static)
        self.watch_view(self.view)

    def watch_view(self, v: ModeView) -> None:
        if not hasattr(self, "_w_text"):
            return
        for m in ("disarmed", "armed", "failsafe", "unknown"):
            self.set_class(v.mode == m, f"-{m}")
        why = f"  [dim]{v.reason}[/]" if v.reason else ""
        text = f"[b]{v.mode.upper()}[/b]{why}\nscenario {v.scenario or '-'}"
        progress = round(v.progress / PROGRESS_STEP) * PROGRESS_STEP if v.scenario else 0.0
        name = v.log_file.rsplit("/", 1)[-1]
        rec = f"[b red]● REC[/] {name}" if v.recording else f"[dim]not recording[/] {name}"
        old = self._shown
        first = old is None
        # heights are fixed (station.tcss): update without a relayout, and only what changed
        if first or old[0] != text:
            self._w_text.update(text, layout=first)
        if first or old[1] != progress:
            self._w_bar.update(progress=progress)
        if first or old[2] != rec:
            self._w_rec.update(rec, layout=first)
        self._shown = (text, progress, rec)
