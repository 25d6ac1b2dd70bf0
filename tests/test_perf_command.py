"""`snorkel-hil perf` itself (hil/commands/perf.py): suite outcomes and exit codes, budgets, --compare.

Fake suites (tests/perf_fake_suites.py) stand in for the benchmarks: a suite that fails, is missing
or overruns its budget makes perf exit 1 and says so, with or without --suite; an overrunning
suite is stopped with every process it started and none of its figures is kept.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from pathlib import Path

import pytest

from hil.commands import perf
from hil.errors import UsageError

HERE = Path(__file__).resolve().parent


@pytest.fixture
def fake_suites(monkeypatch):
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]))
    suites = {
        "good": ("perf_fake_suites:ok", 30.0),
        "broken": ("perf_fake_suites:fails", 30.0),
        "absent": ("perf_fake_suites_not_there:run", 30.0),
        "slow": ("perf_fake_suites:slow", 3.0),
        "orphan": ("perf_fake_suites:leaves_a_child", 3.0),
    }
    monkeypatch.setattr(perf, "SUITES", suites)
    return suites


def _args(suite="all", json_=True, compare=None):
    return argparse.Namespace(suite=suite, json=json_, compare=compare)


def test_all_suites_ok_exit_0_with_their_figures_and_outcome(fake_suites, monkeypatch, capsys):
    monkeypatch.setattr(perf, "SUITES", {"good": fake_suites["good"]})
    assert perf.run(_args()) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["fake_rate_per_s"] == 200.0 and out["suites"]["good"]["status"] == "ok"
    assert 0.0 < out["good_suite_wall_s"] < 30.0


def test_perf_names_the_interpreter_it_measured_on(fake_suites, monkeypatch, capsys):
    monkeypatch.setattr(perf, "SUITES", {"good": fake_suites["good"]})
    assert perf.run(_args()) == 0
    it = json.loads(capsys.readouterr().out)["interpreter"]
    assert it["executable"] == os.path.realpath(sys._base_executable)  # the venv's base CPython
    assert it["version"] == platform.python_version() and it["build"] and it["compiler"]
    assert perf.run(_args(json_=False)) == 0
    assert f"{it['executable']} (Python {it['version']}" in capsys.readouterr().out


def test_a_suite_reporting_an_earlier_suites_key_fails_and_overwrites_nothing(fake_suites, monkeypatch, capsys):
    monkeypatch.setattr(perf, "SUITES", {"good": fake_suites["good"], "again": fake_suites["good"]})
    assert perf.run(_args()) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["suites"]["good"]["status"] == "ok" and out["suites"]["again"]["status"] == "failed"
    assert "fake_rate_per_s" in out["suites"]["again"]["error"] and out["fake_rate_per_s"] == 200.0


def test_a_failing_or_missing_suite_makes_plain_perf_exit_1_and_says_which(fake_suites, monkeypatch, capsys):
    monkeypatch.setattr(perf, "SUITES", {k: fake_suites[k] for k in ("good", "broken", "absent")})
    assert perf.run(_args()) == 1
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    assert out["suites"]["broken"]["status"] == "failed" and "the fake bench broke" in out["suites"]["broken"]["error"]
    assert out["suites"]["absent"]["status"] == "missing"
    assert out["fake_rate_per_s"] == 200.0  # the good suite's figures still there
    assert "suite 'broken' failed" in cap.err and "suite 'absent' missing" in cap.err


def test_naming_a_missing_suite_is_an_error(fake_suites):
    with pytest.raises(perf.SuiteUnavailable, match="perf_fake_suites_not_there"):
        perf.run(_args("absent"))


def test_an_over_budget_suite_is_stopped_reported_and_exits_1_without_figures(fake_suites, monkeypatch, capsys):
    monkeypatch.setattr(perf, "SUITES", {"slow": fake_suites["slow"]})
    assert perf.run(_args()) == 1
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    o = out["suites"]["slow"]
    assert o["status"] == "over_budget" and 3.0 <= o["wall_s"] < 15.0 and "3 s budget" in o["error"]
    assert "never_reported" not in out and "slow_suite_wall_s" not in out
    assert "suite 'slow' over budget" in cap.err


def test_an_over_budget_suite_is_stopped_with_the_processes_it_started(fake_suites, monkeypatch, tmp_path):
    monkeypatch.setattr(perf, "SUITES", {"orphan": fake_suites["orphan"]})
    pid_file = tmp_path / "child.pid"
    monkeypatch.setenv("PERF_FAKE_PID_FILE", str(pid_file))
    figures, outcome = perf.run_suite("orphan")
    assert outcome["status"] == "over_budget" and figures == {}
    pid = int(pid_file.read_text())  # the suite's own child, started before the budget ran out
    assert not _alive(pid)


def _alive(pid: int) -> bool:
    """Running (a zombie waiting for its reaper is dead)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


def test_compare_prints_each_figure_beside_the_stored_one_and_the_ratio(fake_suites, monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(perf, "SUITES", {"good": fake_suites["good"]})
    old = tmp_path / "old.json"
    old.write_text(json.dumps({"fake_rate_per_s": 100.0, "gone_figure": 3.0, "fake_label": "y"}))
    assert perf.run(_args(json_=False, compare=str(old))) == 0
    lines = {ln.split()[0]: ln.split() for ln in capsys.readouterr().out.splitlines()[1:]}
    assert lines["fake_rate_per_s"][1:] == ["200", "100", "2"]
    assert lines["gone_figure"][1:] == ["-", "3", "-"]
    assert "fake_label" not in lines


@pytest.mark.parametrize("content,match", [("{not json", "is not JSON"), ("[1, 2]", "expected a JSON object")])
def test_compare_with_a_bad_file_is_one_clear_error_before_any_suite_runs(fake_suites, tmp_path, content, match):
    bad = tmp_path / "bad.json"
    bad.write_text(content)
    with pytest.raises(UsageError, match=match):
        perf.run(_args(compare=str(bad)))
    with pytest.raises(UsageError, match="cannot read"):
        perf.run(_args(compare=str(tmp_path / "none.json")))
