"""Issue 12, real-time logs: the vehicle records its own inputs (the ``vehicle_input`` channel) and
a real-time run replays from them with 0 mismatches, faults, tether cut, failsafe, re-arm, timer
steps and a stall included (tests/scripts/replay_realtime_session.py records the run).  Without
that record the same log does not replay; a hole in it is reported, with where, and not exact.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from fixtures_log import copy_log
from netns_session import run_session

HERE = Path(__file__).resolve().parent
pytestmark = [
    pytest.mark.realtime,
    pytest.mark.skipif(shutil.which("unshare") is None, reason="needs unshare for a private network namespace"),
]


@pytest.fixture(scope="module")
def session():
    out = run_session(HERE / "scripts" / "replay_realtime_session.py", timeout_s=180)
    assert "error" not in out and "session_error" not in out, out
    yield out
    shutil.rmtree(Path(out["log"]).parent, ignore_errors=True)


def replay_json(path: Path) -> tuple[int, dict]:
    from test_replay import replay_cli

    rc, out, err = replay_cli(str(path), "--json")
    return rc, json.loads(out)


def test_realtime_run_with_faults_cut_failsafe_and_rearm_replays_exact(session) -> None:
    o = session
    assert o["arm"][0] and o["switch"][0] and o["rearm"][0], o
    assert o["cut"]["cut"] is True and o["mode_after_restore"] == "failsafe"  # the cut lasted past failsafe_s
    assert {"disarmed", "armed", "failsafe"} <= set(o["recorded_modes"])
    r = o["replay"]
    assert r["transport"] == "realtime-udp" and r["driven_by"] == "input record"
    assert r["mismatches"] == 0 and r["first_divergence"] is None
    assert r["frames_compared"] == r["frames_recorded_tx"] > 700
    assert r["verdict"] == "exact" and r["exact"] is True and r["gaps"] == []
    assert r["steps"] == r["expected_steps"] == o["steps"]
    # frames counted as bad, counted by the replay as the vehicle counted them (run_end says how many;
    # a different count would make it not exact)
    assert r["bad_frames"] == {"unknown_id": o["bad_frames_sent"] // 2, "bad_dlc": o["bad_frames_sent"] // 2}
    # the wall-clock inputs were there: timer steps and a stall (SIGSTOP), its resync, and the
    # link's changes (attach, arm, switch, failsafe, re-arm at least)
    held = r["input_record"]
    assert held["timer_steps"] >= 1 and held["stalls"] >= 1 and held["resyncs"] >= 1, (held, o["timeline_s"])
    assert held["sync_steps"] + held["timer_steps"] < r["steps"]  # the resync passed over steps without control
    assert held["applied"] >= 5, held


def test_realtime_log_without_its_input_record_does_not_replay_exactly(session, tmp_path: Path) -> None:
    """The record is what makes it exact: the same log without it mismatches (the recorded vehicle
    waited disarmed, went to failsafe; a replay on the SYNC trigger stays armed)."""
    stripped = tmp_path / "no-input-record.mcap"
    kept = lambda topic, seq, i: not topic.endswith("/vehicle_input")  # noqa: E731
    assert copy_log(Path(session["log"]), stripped, kept, renumber=True) > 100  # as if never recorded
    rc, r = replay_json(stripped)
    assert rc == 1 and r["driven_by"] == "sync" and r["gaps"] == []
    assert r["mismatches"] > 0 and r["verdict"] == "not exact"


def test_hole_in_the_input_record_is_reported_with_where_and_not_exact(session, tmp_path: Path) -> None:
    holed = tmp_path / "hole.mcap"
    src = Path(session["log"])
    removed: list[int] = []

    def keep(topic: str, seq: int, i: int) -> bool:
        if topic.endswith("/vehicle_input") and i == 60:  # the 61st record: a step's
            removed.append(seq)
            return False
        return True

    assert copy_log(src, holed, keep) == 1
    rc, r = replay_json(holed)
    assert rc == 1 and r["verdict"] == "not exact" and r["exact"] is False
    assert len(r["gaps"]) == 1
    g = r["gaps"][0]
    assert g["after_sequence"] == removed[0] - 1 and g["missing"] == 1
    assert 50 <= g["step"] <= 70  # the step whose record is missing (a few records are not steps)
    assert any(f"after sequence {removed[0] - 1} (in step {g['step']})" in n for n in r["notes"]), r["notes"]


def test_bad_frames_counted_otherwise_than_by_the_vehicle_is_not_exact(session, tmp_path: Path) -> None:
    """The replay's bad-frame count is checked against the vehicle's own (run_end): a log whose
    vehicle says it counted one more is not exact, and the note gives both counts."""
    told = tmp_path / "bad-count.mcap"

    def more(name: str, d: dict) -> dict:
        if name == "run_end":
            bad = json.loads(d["vehicle_bad_frames"])
            d["vehicle_bad_frames"] = json.dumps({**bad, "unknown_id": bad["unknown_id"] + 1})
        return d

    copy_log(Path(session["log"]), told, lambda *a: True, more)
    rc, r = replay_json(told)
    assert rc == 1 and r["verdict"] == "not exact" and r["mismatches"] == 0, r
    n = session["bad_frames_sent"] // 2
    assert any(f"'unknown_id': {n + 1}" in x and f"'unknown_id': {n}" in x for x in r["notes"]), r["notes"]
