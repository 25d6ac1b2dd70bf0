"""One DOF: reference vs measured plot, error, thrust demand, controller and AFSM adaptation state."""
from __future__ import annotations

import math

from textual.app import ComposeResult
from textual.containers import Vertical
from textual.reactive import reactive
from textual.widgets import Static

from station.model import DOF_UNITS, DofView
from station.widgets.plot import MEAS_STYLE, REF_STYLE, BraillePlot


def fmt(v: float, spec: str = "+.3f") -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


class DofPanel(Vertical):
    """Panel for one DOF; the app sets ``view`` on its redraw timer."""

    view: reactive[DofView | None] = reactive(None)

    def __init__(self, dof: str, **kwargs: object) -> None:
        super().__init__(id=f"dof-{dof}", classes="dof-panel", **kwargs)  # type: ignore[arg-type]
        self.dof = dof
        self.border_title = f"{dof.upper()}  [{REF_STYLE}]━ ref[/] [{MEAS_STYLE}]━ meas[/]"

    def compose(self) -> ComposeResult:
        yield Static(id=f"dof-{self.dof}-info", classes="dof-info")
        yield BraillePlot(id=f"dof-{self.dof}-plot", classes="dof-plot")

    def watch_view(self, view: DofView | None) -> None:
        if view is None:
            return
        pos, _vel = DOF_UNITS[self.dof]
        ctl = view.controller.upper()
        self.border_subtitle = ctl
        self.set_class(view.saturated, "-saturated")
        spec = "+.1f" if pos == "deg" else "+.3f"
        line1 = (f"[b]{ctl:<7}[/b] ref {fmt(view.reference, spec)}  meas {fmt(view.measured, spec)}  "
                 f"err [b]{fmt(view.error, spec)}[/b] {pos}")
        line2 = f"tau dem {fmt(view.tau_demand, '+.2f')}  app {fmt(view.tau_applied, '+.2f')}"
        if view.saturated:
            line2 += "  [reverse] SAT [/reverse]"
        if view.controller.startswith("afsm"):
            line2 += f"  |θf| {fmt(view.theta_f_norm, '.3f')}  ĝ {fmt(view.g_hat, '.3f')}"
        self.query_one(".dof-info", Static).update(f"{line1}\n{line2}")

    def plot(self, view: DofView) -> None:
        """Redraw the plot (cheap: station/widgets/plot.py; the app may still do it at a lower rate)."""
        self.query_one(BraillePlot).view = view
