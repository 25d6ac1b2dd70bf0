"""`paper --plots DIR`: one PNG per experiment (Figs. 6-16 style), of the runs the table reports."""

from __future__ import annotations

import numpy as np
import pytest

from hil import paper
from hil.paper import EXPERIMENTS
from hil.plots import write_paper_plots

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_paper_plots_plot_the_tabulated_runs_one_png_per_experiment(tmp_path, monkeypatch):
    import hil.runner

    runs = []
    real = hil.runner.run_inproc
    monkeypatch.setattr(hil.runner, "run_inproc", lambda *a, **k: runs.append(1) or real(*a, **k))
    rows = paper.run_rows(paper.cases(None, [3], series_seed=3), workers=0)
    paths = write_paper_plots(tmp_path / "figs", rows)
    assert len(runs) == 20  # the figures ran nothing of their own
    assert sorted(p.name for p in paths) == sorted(f"{e}.png" for e in EXPERIMENTS)
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == sorted(f"{e}.png" for e in EXPERIMENTS)
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == PNG and len(data) > 20_000  # a real figure, not an empty canvas
    # the plotted series are the tabulated runs: the table's metric recomputed from them (the
    # paper's mean |reference - actual| after the adaptation window, hil/metrics.py)
    checked = 0
    for r in rows:
        s = r["series"]
        if s["dof"] == "yaw" and s["kind"] == "position":
            continue  # wrapped angle: the same formula after wrapping, not repeated here
        after = s["t"] >= s["window"] - 1e-9
        metric = "velocity_error" if s["kind"] == "velocity" else "position_error"
        mine = float(np.mean(np.abs(s["ref"][after] - s["act"][after])))
        assert mine == pytest.approx(r[f"{s['dof']}.{metric}"], rel=1e-12, abs=1e-15), r["case_id"]
        assert s["seed"] == r["run_seed"] == 3
        checked += 1
    assert checked == 12  # 5.1 square and triangle (yaw rate), 5.3 (depth), four controllers each


def test_plots_refuse_rows_without_the_series_of_every_controller(tmp_path):
    with pytest.raises(ValueError, match="no series of paper-5.1-square with pi, sm, afsm, afsm-aw"):
        write_paper_plots(tmp_path, [])
