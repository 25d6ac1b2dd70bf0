"""`paper --plots DIR`: one PNG per experiment (Figs. 6-16 style)."""

from __future__ import annotations

import pytest

from hil.paper import EXPERIMENTS
from hil.plots import write_paper_plots

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_write_paper_plots_writes_one_png_per_experiment(tmp_path):
    paths = write_paper_plots(tmp_path / "figs", seed=3)
    assert sorted(p.name for p in paths) == sorted(f"{e}.png" for e in EXPERIMENTS)
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == sorted(f"{e}.png" for e in EXPERIMENTS)
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == PNG and len(data) > 20_000  # a real figure, not an empty canvas
