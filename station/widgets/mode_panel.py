"""Mode (disarmed / armed / failsafe), scenario with its progress, and recording status."""
from __future__ import annotations

from textual.app import ComposeResult
from textual.containers import Vertical
from textual.reactive import reactive
from textual.widgets import ProgressBar, Static

from station.model import ModeView


class ModePanel(Vertical):
    view: reactive[ModeView] = reactive(ModeView())

    def compose(self) -> ComposeResult:
        yield Static(id="mode-text")
        yield ProgressBar(total=1.0, show_eta=False, id="scenario-progress")
        yield Static(id="recording-text")

    def on_mount(self) -> None:
        self.border_title = "Mode"
        self.watch_view(self.view)

    def watch_view(self, v: ModeView) -> None:
        for m in ("disarmed", "armed", "failsafe", "unknown"):
            self.set_class(v.mode == m, f"-{m}")
        why = f"  [dim]{v.reason}[/]" if v.reason else ""
        self.query_one("#mode-text", Static).update(
            f"[b]{v.mode.upper()}[/b]{why}\nscenario {v.scenario or '-'}")
        self.query_one(ProgressBar).update(progress=v.progress if v.scenario else 0.0)
        name = v.log_file.rsplit("/", 1)[-1]
        rec = f"[b red]● REC[/] {name}" if v.recording else f"[dim]not recording[/] {name}"
        self.query_one("#recording-text", Static).update(rec)
