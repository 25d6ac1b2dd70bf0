"""`snorkel-hil log ...` and merge."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drivers import logread
from drivers.cli import main
from drivers.recorder import Recorder
from hil.errors import LogError
from hil.perf_log import bench_message_class

Sample = bench_message_class()
T0 = 1_765_000_000_000_000_000


def _log(path: Path, topic: str, times: list[int], meta: dict | None = None) -> Path:
    with Recorder(path, meta) as rec:
        for i, t in enumerate(times):
            rec.write(topic, Sample(seq=i, x=t / 1e9), t)
    return path


def test_merge_two_sides_by_log_time(tmp_path: Path) -> None:
    a = _log(
        tmp_path / "station.mcap",
        "snorkel/v1/telemetry",
        [T0 + i * 10_000_000 for i in range(100)],
        {"run": {"seed": "3"}},
    )
    b = _log(
        tmp_path / "can.mcap",
        "snorkel/v1/can",
        [T0 + i * 1_000_000 + 500 for i in range(1000)],
        {"run": {"seed": "3"}, "bus": {"interface": "vcan0"}},
    )
    inf = logread.merge(a, b, tmp_path / "run.mcap")
    assert inf.complete and inf.message_count == 1100
    assert {c.topic: c.message_count for c in inf.channels} == {"snorkel/v1/telemetry": 100, "snorkel/v1/can": 1000}
    assert inf.metadata == {"run": {"seed": "3"}, "bus": {"interface": "vcan0"}}
    times = [m.log_time_ns for m in logread.iter_messages(tmp_path / "run.mcap")]
    assert times == sorted(times) and times[0] == T0 and times[-1] == T0 + 999 * 1_000_000 + 500

    # same topic on both sides, same messages: written once
    inf2 = logread.merge(a, a, tmp_path / "aa.mcap")
    assert inf2.message_count == 100

    # same topic, different schema: refused
    from google.protobuf.timestamp_pb2 import Timestamp

    with Recorder(tmp_path / "other.mcap") as rec:
        rec.write("snorkel/v1/telemetry", Timestamp(seconds=1), T0)
    with pytest.raises(LogError, match="cannot be merged"):
        logread.merge(a, tmp_path / "other.mcap", tmp_path / "bad.mcap")

    # damaged input: refused with the fix
    data = b.read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    with pytest.raises(LogError, match="cut.mcap: damaged.*log recover"):
        logread.merge(a, tmp_path / "cut.mcap", tmp_path / "bad.mcap")


@settings(max_examples=40, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    a_times=st.lists(st.integers(0, 60), min_size=1, max_size=60),
    b_times=st.lists(st.integers(0, 60), min_size=1, max_size=60),
    a_sorted=st.booleans(),
)
def test_merge_in_file_order_writes_the_file_the_log_time_ordered_read_writes(
    tmp_path_factory, a_times: list[int], b_times: list[int], a_sorted: bool
) -> None:
    """The merge reads each log in file order and merges the two streams as they are; a log whose
    file order is not its log-time order (``a_sorted`` False, most draws) is merged through mcap's
    ordered read. Either way the file is the one the ordered read writes, byte for byte, and its
    messages are in log-time order. Equal log times (drawn often) keep their order in the file."""
    from drivers.logread.joining import _OutOfLogTimeOrder, merge_logs

    d = tmp_path_factory.mktemp("merge")
    written = sorted(a_times) if a_sorted else a_times  # a's messages in the order of its file
    a = _log(d / "a.mcap", "snorkel/v1/telemetry", [T0 + t for t in written])
    b = _log(d / "b.mcap", "snorkel/v1/can", [T0 + t for t in sorted(b_times)])
    inf = logread.merge(a, b, d / "merged.mcap")
    merge_logs(a, b, d / "ordered.mcap", file_order=False)
    assert (d / "merged.mcap").read_bytes() == (d / "ordered.mcap").read_bytes()
    times = [m.log_time_ns for m in logread.iter_messages(d / "merged.mcap")]
    assert times == sorted(times) and inf.message_count == len(a_times) + len(b_times)
    if written != sorted(written):
        with pytest.raises(_OutOfLogTimeOrder):
            merge_logs(a, b, d / "file-order.mcap", file_order=True)


def test_cli_info_check_recover_merge(tmp_path: Path, capsys) -> None:
    a = _log(tmp_path / "a.mcap", "nav", [T0 + i * 1_000_000 for i in range(3000)], {"run": {"scenario": "yaw"}})
    assert main(["log", "info", str(a), "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["message_count"] == 3000 and j["complete"] and j["metadata"] == {"run": {"scenario": "yaw"}}
    assert j["channels"][0]["topic"] == "nav" and j["channels"][0]["schema_name"] == "snorkel.bench.Sample"
    assert abs(j["duration_s"] - 2.999) < 1e-9

    assert main(["log", "info", str(a)]) == 0
    assert "3000 on 1 channels" in capsys.readouterr().out

    assert main(["log", "check", str(a)]) == 0
    assert ": ok;" in capsys.readouterr().out

    data = a.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    assert main(["log", "check", str(cut), "--json"]) == 1
    rep = json.loads(capsys.readouterr().out)
    assert not rep["complete"] and rep["message_count"] > 0 and rep["problems"]

    assert main(["log", "recover", str(cut)]) == 0
    assert "messages" in capsys.readouterr().out
    fixed = tmp_path / "cut.recovered.mcap"
    assert logread.check(fixed).ok and logread.info(fixed).message_count == rep["message_count"]

    assert main(["log", "merge", str(a), str(fixed), "-o", str(tmp_path / "m.mcap"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["message_count"] == 3000  # fixed is a prefix of a: duplicates once


@pytest.mark.parametrize(
    "content, problem", [(None, "no such file"), (b"", "empty file"), (b"PK\x03\x04zip", "bad magic")]
)
def test_cli_bad_input_one_line_error(tmp_path: Path, capsys, content, problem) -> None:
    p = tmp_path / "bad.mcap"
    if content is not None:
        p.write_bytes(content)
    for action in (["info"], ["check"], ["recover"], ["export-can"]):
        argv = ["log", *action, str(p)] + ([str(tmp_path / "o.asc")] if action == ["export-can"] else [])
        assert main(argv) == 1  # runtime error: the file is not a usable log
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and str(p) in err and problem in err, err
