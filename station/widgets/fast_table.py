"""A Rich table whose numbers change at every sample, re-rendered by substitution, not by Rich.

A Rich ``Table`` costs ~7 ms to render for the 8-row nodes table (measure every cell, pad, justify),
and the thrusters' and nodes' numbers change at every sample.  But their formats are fixed-width
(``+7.1f``, ``5.2f``): between two samples only the digits change, never a column width, a style or
a segment boundary.  So ``FastTable`` renders the real Rich table once per *shape* (the render width,
the text of the fixed cells, the length of each varying cell) with every varying cell replaced by a
placeholder of the same length, caches its segments, and on each update writes the digits into the
placeholder segments.  Same segments and styles as Rich's own table, by construction (the snapshot
tests see no difference); a changed shape (a name, a state, a longer number) renders Rich again.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

from rich.console import Console, ConsoleOptions, RenderResult
from rich.segment import Segment
from rich.table import Table

_PUA = 0xE000  # private-use code points (one cell wide), never in the station's own text


class FastTable:
    """A Rich renderable: ``make_table()`` gives the empty table (columns), ``rows`` its cells.

    Cells of the columns in ``varying`` must be plain text (no markup); the other cells may hold
    markup and are part of the shape.
    """

    def __init__(
        self, make_table: Callable[[], Table], rows: Sequence[Sequence[str]], varying: Iterable[int], cache: dict
    ) -> None:
        self.make_table = make_table
        self.rows = rows
        self.varying = frozenset(varying)
        self._cache = cache  # shared by the widget across updates: (width, shape) -> template segments

    def _shape(self) -> tuple:
        return tuple(tuple(len(c) if i in self.varying else c for i, c in enumerate(row)) for row in self.rows)

    def _template(self, console: Console, options: ConsoleOptions) -> list[tuple[Segment, list[tuple[int, int, int]]]]:
        """Segments of the table with placeholders, each with (start, end, cell index) of the placeholders in it."""
        table = self.make_table()
        cells: list[str] = []
        for row in self.rows:
            out = []
            for i, c in enumerate(row):
                if i in self.varying:
                    out.append(chr(_PUA + len(cells)) * len(c))
                    cells.append(c)
                else:
                    out.append(c)
            table.add_row(*out)
        if len(cells) > 6000:
            raise ValueError("FastTable: too many varying cells")
        template = []
        for seg in console.render(table, options):
            text, holes, k = seg.text, [], 0
            while k < len(text):
                code = ord(text[k]) - _PUA
                if 0 <= code < len(cells):
                    j = k
                    while j < len(text) and text[j] == text[k]:
                        j += 1
                    holes.append((k, j, code))
                    k = j
                else:
                    k += 1
            template.append((seg, holes))
        return template

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        key = (options.max_width, self._shape())
        template = self._cache.get(key)
        if template is None:
            if len(self._cache) > 16:
                self._cache.clear()
            template = self._cache[key] = self._template(console, options)
        values = [c for row in self.rows for i, c in enumerate(row) if i in self.varying]
        for seg, holes in template:
            if not holes:
                yield seg
                continue
            text, parts, k = seg.text, [], 0
            for start, end, cell in holes:
                parts.append(text[k:start])
                parts.append(values[cell])
                k = end
            parts.append(text[k:])
            yield Segment("".join(parts), seg.style, seg.control)
