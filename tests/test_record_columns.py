"""The run record's columns: every row added shows up, in order, whenever the columns are read."""

from __future__ import annotations

from types import SimpleNamespace

from hil.record import TRUTH_KEYS
from hil.runner import Bench


def _truth(k: int):
    state = SimpleNamespace(depth=1.0 + k, psi=0.1 * k, u=0.2 * k, w=-0.1 * k, r=0.01 * k, omega=(k, -k, 2 * k, 0.5))
    return SimpleNamespace(t_s=0.1 * k, state=state, thrust_N=(1.0, 2.0, 3.0, float(k)), surge_distance_m=0.3 * k)


def test_rows_read_mid_run_and_after_are_all_there_in_order():
    record = Bench.load("paper-5.1-square").make_record()
    assert record.truth_cols == {}  # no row yet: no column yet
    for k in range(3):
        record.add_truth(_truth(k))
    cols = record.truth_cols
    assert list(cols) == list(TRUTH_KEYS) and cols["t"] == [0.0, 0.1, 0.2]
    for k in range(3, 5):
        record.add_truth(_truth(k))
    again = record.truth_cols
    assert again is cols  # the same columns, extended
    assert again["t"] == [0.1 * k for k in range(5)]
    assert again["thrust3.true"] == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert again["omega1"] == [0, -1, -2, -3, -4]
    assert all(len(v) == 5 for v in again.values())


def test_loaded_columns_replace_the_half_they_belong_to():
    record = Bench.load("paper-5.1-square").make_record()
    record.add_truth(_truth(1))
    record.truth_cols = {"t": [5.0, 6.0]}
    assert record.truth_cols == {"t": [5.0, 6.0]}
    assert record.control_cols == {}
