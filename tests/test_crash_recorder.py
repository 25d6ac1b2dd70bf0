"""Recorder kill campaign (hil/recorder_kills.py, `snorkel-hil crash recorder`), short: 4 SIGKILLs of
the processes that write a real-time bench run's log (the recorder `snorkel-hil record`, the
vehicle's CAN tap), each followed by `log recover` + `log check`; the 100-kill figures are in
docs/reliability.md.  Also the campaign's own judge on made-up logs: a hole in the control steps,
a witnessed message older than 1 s missing, a CAN sequence not starting at 1 are each caught."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from drivers.link import keys
from drivers.proto import can_pb2, telemetry_pb2
from drivers.recorder import Recorder
from hil.recorder_kills import MAX_LOSS_S, Kill, analyse

ROOT = Path(__file__).resolve().parents[1]
SNORKEL = Path(sys.executable).parent / "snorkel-hil"
pytestmark = pytest.mark.timeout(300)


def _processes_naming(text: str) -> list[str]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            if text in cmd:
                out.append(f"{d.name} {cmd}")
    return out


def test_four_sigkills_of_log_writers_each_recover_to_a_checked_log_losing_under_one_second() -> None:
    r = subprocess.run(
        [str(SNORKEL), "crash", "recorder", "--kills", "4", "--window-s", "3", "--seed", "5", "--json"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=280,
    )
    if "Operation not permitted" in r.stderr:
        pytest.skip("cannot create a network namespace here (unshare --net needs root)")
    assert r.stdout.strip(), r.stderr[-3000:]
    rep = json.loads(r.stdout)
    assert rep["ok"] and r.returncode == 0, json.dumps(rep["failures"], indent=1) + r.stderr[-2000:]
    assert rep["kills"] == 4 and rep["per_target"] == {"recorder": 2, "vehicle": 2}
    for k in rep["runs"]:
        assert k["recovered"] and k["hole"] == "" and k["orphans"] == [], k
        assert 0.0 <= k["loss_s"] <= MAX_LOSS_S, k
        assert k["witnessed"] > 0, k  # the witness (a station session / a bus listener) saw the run
        if k["target"] == "vehicle" and k["messages"]:  # the tap numbers its frames from 1: the file starts there
            assert k["first"] == 1 and k["last"] == k["messages"], k
    assert rep["worst_loss_s"] <= MAX_LOSS_S
    time.sleep(0.5)
    for k in rep["runs"]:  # every process of every run ended (they carry the run's vehicle id)
        assert not _processes_naming(k["vehicle_id"]), _processes_naming(k["vehicle_id"])


# ---- the judge, on made-up logs -------------------------------------------------------------------


def _control_log(path: Path, steps: list[int], t0_ns: int, vid: str = "v") -> list[tuple[str, int, int]]:
    """A complete log of Control messages at 0.1 s; returns what a witness would have seen."""
    topic = keys.key(vid, "control")
    seen = []
    with Recorder(path) as rec:
        for s in steps:
            t = t0_ns + s * 100_000_000
            rec.write(topic, telemetry_pb2.Control(stamp_ns=t, step=s), t, t)
            seen.append((topic, t, t))
    return seen


def test_the_judge_passes_a_gapless_log_and_measures_its_loss(tmp_path: Path) -> None:
    t0 = time.time_ns()
    seen = _control_log(tmp_path / "a.mcap", list(range(20)), t0)
    seen.append((keys.key("v", "control"), t0 + 20 * 100_000_000, t0 + 20 * 100_000_000))  # not in the file
    k = Kill(0, "recorder", 1.0)
    t_kill = t0 + 2_100_000_000
    analyse(k, tmp_path / "a.mcap", t_kill, tmp_path, seen)
    assert k.verdict == "held", k
    assert k.loss_s == pytest.approx(0.1, abs=1e-6) and k.newest_s == pytest.approx(0.2, abs=1e-6)
    assert k.missing == 1 and k.witnessed == 21


def test_the_judge_fails_a_hole_in_the_control_steps(tmp_path: Path) -> None:
    t0 = time.time_ns()
    seen = _control_log(tmp_path / "a.mcap", [0, 1, 2, 4, 5], t0)
    k = Kill(0, "recorder", 1.0)
    analyse(k, tmp_path / "a.mcap", t0 + 600_000_000, tmp_path, seen)
    assert k.hole == "2->4" and not k.held


def test_the_judge_fails_a_witnessed_message_older_than_the_bound_missing(tmp_path: Path) -> None:
    t0 = time.time_ns()
    seen = _control_log(tmp_path / "a.mcap", list(range(5)), t0)
    late = t0 + 500_000_000
    seen.append((keys.key("v", "control"), late, late))  # arrived, never written, 1.5 s before the kill
    k = Kill(0, "recorder", 1.0)
    analyse(k, tmp_path / "a.mcap", late + 1_500_000_000, tmp_path, seen)
    assert k.loss_s == pytest.approx(1.5, abs=1e-6) and not k.held, k


def test_the_judge_fails_a_can_log_that_does_not_start_at_frame_1(tmp_path: Path) -> None:
    t0 = time.time_ns()
    topic = keys.key("v", "can")
    with Recorder(tmp_path / "c.mcap") as rec:
        for seq in range(3, 10):
            rec.write(topic, can_pb2.CanFrame(stamp_ns=t0 + seq), t0 + seq, t0 + seq, sequence=seq)
    k = Kill(0, "vehicle", 1.0)
    analyse(k, tmp_path / "c.mcap", t0 + 100_000_000, tmp_path)
    assert k.hole == "0->3" and not k.held, k


def test_the_judge_fails_a_can_log_lacking_a_frame_the_bus_carried_over_a_second_before_the_kill(
    tmp_path: Path,
) -> None:
    t0 = time.time_ns()
    topic = keys.key("v", "can")
    with Recorder(tmp_path / "c.mcap") as rec:
        for seq in range(1, 6):
            rec.write(topic, can_pb2.CanFrame(stamp_ns=t0 + seq), t0 + seq, t0 + seq, sequence=seq)
    arrivals = [t0 + i * 100_000_000 for i in range(8)]  # 8 frames on the bus, the file holds 5
    k = Kill(0, "vehicle", 1.0)
    analyse(k, tmp_path / "c.mcap", t0 + 1_700_000_000, tmp_path, bus_arrivals=arrivals)
    assert k.missing == 3 and k.loss_s == pytest.approx(1.2, abs=1e-6) and not k.held, k
    k = Kill(1, "vehicle", 1.0)
    analyse(k, tmp_path / "c.mcap", t0 + 1_000_000_000, tmp_path, bus_arrivals=arrivals)
    assert k.loss_s == pytest.approx(0.5, abs=1e-6) and k.held, k
