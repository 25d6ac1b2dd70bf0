"""The error norms are taken after the adaptation window (Section 5): a run that ended within it
(an operator who quit the bench early) has none, and says why, rather than a table of NaN."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from hil.commands.common import metrics_table
from hil.metrics import dof_metrics, no_norms
from hil.runner import Bench, result_json, run_inproc


def _args(t):
    n = len(t)
    z = np.zeros(n)
    return (t, z, z, z, z, np.zeros((n, 4)), 10.0, "yaw", 40.0)


def test_no_norms_names_the_last_period_and_the_window_when_the_run_ended_inside_it():
    t = np.arange(383) * 0.1
    reason = no_norms(t, 40.0)
    assert reason is not None and "38.2 s" in reason and "40 s adaptation window" in reason
    assert "no control period" in no_norms(np.zeros(0), 40.0)
    with pytest.raises(ValueError, match="no error norms: the run ended"):
        dof_metrics(*_args(t))


def test_a_run_that_reaches_the_window_by_one_period_has_finite_norms():
    t = np.arange(401) * 0.1  # the last period at 40.0 s
    assert no_norms(t, 40.0) is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "mean of empty slice"
        m = dof_metrics(*_args(t))
    assert all(math.isfinite(v) for v in m.values())


def test_a_record_cut_within_the_window_gives_run_json_without_norms_and_a_table_that_says_why():
    bench = Bench.load("paper-5.1-square", "yaw=afsm")
    record, info = run_inproc(bench)
    full = result_json(bench, record, info)
    assert set(full["dofs"]) == {"surge", "heave", "yaw"} and "no_metrics" not in full
    # the first 383 control steps only: what the bench has when the operator quits at 38 s
    record.truth_cols = {k: v[:383] for k, v in record.truth_cols.items()}
    record.control_cols = {k: v[:383] for k, v in record.control_cols.items()}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cut = result_json(bench, record, info)
    assert cut["dofs"] == {} and "38.2 s" in cut["no_metrics"] and "40 s" in cut["no_metrics"]
    json.loads(json.dumps(cut), parse_constant=lambda c: pytest.fail(f"{c} in run JSON"))
    table = metrics_table(cut)
    assert "no error norms: the run ended" in table and "nan" not in table
