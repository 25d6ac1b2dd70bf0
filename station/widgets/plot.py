"""A cheap reference-vs-measured plot in braille dots (replaces textual-plotext in the DOF panels).

plotext rebuilt its whole figure per call (~10 ms a plot, so 3 plots at 12 Hz took ~40 % of a core
and the plots had to redraw at 2 Hz).  ``BraillePlot`` maps the (decimated) samples straight to a
2x4-dots-per-cell grid and builds one Rich ``Text`` per redraw: well under 1 ms for a 50x12 plot,
so the plots redraw with every frame.  The result is cached on (view, size): a redraw with the
same data or an unchanged size costs nothing.

Layout: a y-axis column of ``label_width`` characters (max, mid, min of the visible range), the
plot area, and one bottom line with the time span.  Reference in ``REF_STYLE``, measured in
``MEAS_STYLE``; a cell with dots of both series shows the measured colour.
"""

from __future__ import annotations

import math

from rich.text import Text
from textual.reactive import reactive
from textual.widget import Widget

from station.model import DofView

REF_STYLE = "bold cyan"
MEAS_STYLE = "bold yellow"
# braille dot bits, indexed [row 0..3][col 0..1]
_BITS = ((0x01, 0x08), (0x02, 0x10), (0x04, 0x20), (0x40, 0x80))


def _fmt(v: float) -> str:
    a = abs(v)
    if a >= 1000:
        return f"{v:.0f}"
    if a >= 10:
        return f"{v:.1f}"
    return f"{v:.2f}"


def render_braille(
    t: tuple[float, ...], series: list[tuple[tuple[float, ...], str]], width: int, height: int, label_width: int = 7
) -> Text:
    """The plot as ``height`` lines of ``width`` cells (see the module docstring)."""
    out = Text(no_wrap=True, overflow="crop")
    pw, ph = width - label_width - 1, height - 1
    if pw < 2 or ph < 1:
        return out
    finite = [v for ys, _ in series for v in ys if v == v and not math.isinf(v)]
    if not t or not finite:
        for r in range(height):
            out.append(" " * width + ("\n" if r < height - 1 else ""))
        return out
    lo, hi = min(finite), max(finite)
    if hi - lo < 1e-9:
        lo, hi = lo - 0.5, hi + 0.5
    pad = 0.05 * (hi - lo)
    lo, hi = lo - pad, hi + pad
    t0, t1 = t[0], t[-1]
    span = (t1 - t0) or 1.0
    xs_px, ys_px = pw * 2, ph * 4
    cells = [[0] * pw for _ in range(ph)]
    owner = [[0] * pw for _ in range(ph)]  # 0 none, i+1 = last series that drew in the cell
    for si, (ys, _style) in enumerate(series):
        prev = None
        for tv, yv in zip(t, ys):
            if yv != yv:
                prev = None
                continue
            x = min(xs_px - 1, int((tv - t0) / span * (xs_px - 1) + 0.5))
            y = min(ys_px - 1, max(0, int((hi - yv) / (hi - lo) * (ys_px - 1) + 0.5)))
            ya, yb = (y, y) if prev is None or prev[0] != x - 1 and prev[0] != x else (min(prev[1], y), max(prev[1], y))
            for yy in range(ya, yb + 1):  # join consecutive samples (steps of a square wave)
                r, c = yy >> 2, x >> 1
                cells[r][c] |= _BITS[yy & 3][x & 1]
                owner[r][c] = si + 1
            prev = (x, y)
    labels = {0: _fmt(hi), ph // 2: _fmt((hi + lo) / 2), ph - 1: _fmt(lo)}
    styles = [s for _, s in series]
    for r in range(ph):
        out.append(labels.get(r, "").rjust(label_width)[:label_width] + "┤", style="dim")
        run_style, run = None, []
        for c in range(pw):
            bits = cells[r][c]
            st = styles[owner[r][c] - 1] if bits else None
            if st != run_style and run:
                out.append("".join(run), style=run_style)
                run = []
            run_style = st
            run.append(chr(0x2800 + bits) if bits else " ")
        if run:
            out.append("".join(run), style=run_style)
        out.append("\n")
    axis = f"{t0 - t1:+.0f} s".ljust(pw - 3) + "now"
    out.append(" " * label_width + "└" + axis[:pw], style="dim")
    return out


class BraillePlot(Widget):
    """Reference and measured position of one DOF; the app sets ``view`` (time relative to now)."""

    DEFAULT_CSS = "BraillePlot { height: 1fr; }"

    view: reactive[DofView | None] = reactive(None, layout=False)

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)  # type: ignore[arg-type]
        self._cache_key: tuple | None = None
        self._cache: Text = Text()
        self.renders = 0

    def render(self) -> Text:
        v = self.view
        w, h = self.size.width, self.size.height
        key = (id(v), w, h)
        if key != self._cache_key:
            self._cache_key = key
            self.renders += 1
            if v is None or not v.t:
                self._cache = render_braille((), [], w, h)
            else:
                self._cache = render_braille(v.t, [(v.ref_series, REF_STYLE), (v.meas_series, MEAS_STYLE)], w, h)
        return self._cache
