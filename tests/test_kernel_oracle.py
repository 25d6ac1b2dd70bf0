"""Compiled vs plain on every paper experiment: the kernels compiled by numba and the same source
as plain Python (NUMBA_DISABLE_JIT=1, in a child process) give every metric within 1e-12 relative
(absolute floor 1e-15), AFSM and AFSM-AW on each experiment's test DOF (they run every kernel: the plant,
AFSM's and AFSM-AW's).
All 20 runs of `paper`: `python -m hil.kernel.oracle --all` (docs/performance.md)."""

from __future__ import annotations

from hil.kernel import JIT_DISABLED
from hil.kernel.oracle import agree, differences, paper_metrics, plain_metrics
from hil.paper import EXPERIMENTS


def test_this_process_runs_the_compiled_kernels():
    assert not JIT_DISABLED  # else the comparison below would be plain against plain


def test_compiled_and_plain_python_kernels_agree_on_every_paper_experiment():
    laws = ("afsm", "afsm-aw")
    compiled, plain = paper_metrics(laws), plain_metrics(laws)
    assert sorted(compiled) == sorted(f"{e}/{c}" for e in EXPERIMENTS for c in laws)
    rows = differences(compiled, plain)
    assert len(rows) >= 2 * 5 * 3 * 6
    bad = [r for r in rows if not agree(r[1], r[2])]
    assert not bad, bad[:5]


def test_the_oracle_comparison_catches_a_difference():
    a = {"r": {"yaw": {"position_error": 0.1, "effort": 0.0}}}
    b = {"r": {"yaw": {"position_error": 0.1 * (1 + 1e-11), "effort": 0.0}}}
    rows = differences(a, b)
    assert rows[0][0] == "r/yaw/position_error" and not agree(rows[0][1], rows[0][2])
    assert agree(0.0, 1e-16) and not agree(0.0, 1e-14)
