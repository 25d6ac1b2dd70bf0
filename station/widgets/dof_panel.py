"""One DOF: reference vs measured plot, error, thrust demand, controller and AFSM adaptation state."""

from __future__ import annotations

import math

from textual.app import ComposeResult
from textual.containers import Vertical
from textual.reactive import reactive
from textual.widgets import Static

from station.model import DofView, dof_units
from station.widgets.plot import MEAS_STYLE, REF_STYLE, BraillePlot


def fmt(v: float, spec: str = "+.3f") -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


class DofPanel(Vertical):
    """Panel for one DOF; the app sets ``view`` on its redraw timer."""

    view: reactive[DofView | None] = reactive(None, repaint=False)  # not the whole panel, plot included

    def __init__(self, dof: str, **kwargs: object) -> None:
        super().__init__(id=f"dof-{dof}", classes="dof-panel", **kwargs)  # type: ignore[arg-type]
        self.dof = dof
        self.border_title = f"{dof.upper()}  [{REF_STYLE}]━ ref[/] [{MEAS_STYLE}]━ meas[/]"
        self._info_text: str | None = None

    def compose(self) -> ComposeResult:
        self._w_info = Static(id=f"dof-{self.dof}-info", classes="dof-info")
        self._w_plot = BraillePlot(id=f"dof-{self.dof}-plot", classes="dof-plot")
        yield self._w_info
        yield self._w_plot

    def watch_view(self, view: DofView | None) -> None:
        if view is None:
            return
        pos, _vel = dof_units(self.dof)
        ctl = view.controller.upper()
        subtitle = f"{ctl} · {view.note}" if view.note else ctl  # disarmed: what the vehicle does with the refs
        if self.border_subtitle != subtitle:  # setting it always repaints the whole panel, plot included
            self.border_subtitle = subtitle
        self.set_class(view.saturated, "-saturated")
        spec = "+.1f" if pos == "deg" else "+.3f"
        line1 = (
            f"[b]{ctl:<7}[/b] ref {fmt(view.reference, spec)}  meas {fmt(view.measured, spec)}  "
            f"err [b]{fmt(view.error, spec)}[/b] {pos}"
        )
        line2 = f"tau dem {fmt(view.tau_demand, '+.2f')}  app {fmt(view.tau_applied, '+.2f')}"
        if view.saturated:
            line2 += "  [reverse] SAT [/reverse]"
        if view.controller.startswith("afsm"):
            line2 += f"  |θf| {fmt(view.theta_f_norm, '.3f')}  ĝ {fmt(view.g_hat, '.3f')}"
        text = f"{line1}\n{line2}"
        if text != self._info_text:
            # .dof-info has a fixed height (station.tcss): repaint it alone, no whole-screen relayout
            self._w_info.update(text, layout=self._info_text is None)
            self._info_text = text

    def plot(self, view: DofView) -> None:
        """Redraw the plot (cheap: station/widgets/plot.py; the app may still do it at a lower rate)."""
        self._w_plot.view = view
