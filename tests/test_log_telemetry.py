"""A bus run's log says how much of the vehicle's telemetry it holds (hil/log_telemetry.py,
`snorkel-hil log info`): the vehicle's telemetry is best effort, so a
sample it published may never reach the recorder, and the log must not hide that."""

from __future__ import annotations

import pytest

from drivers.logread.records import ChannelInfo, LogInfo
from hil.errors import LogError
from hil.log_telemetry import summary_line, telemetry_received


def _info(counts: dict[str, int], published: str | None) -> LogInfo:
    chans = [ChannelInfo(f"snorkel/v1/{k}", "snorkel.X", "protobuf", n) for k, n in counts.items()]
    meta = {"run_end": {"wall_s": "1.0"} | ({} if published is None else {"telemetry_published": published})}
    return LogInfo("run.mcap", 1, True, "", "", chans, sum(counts.values()), 0, 1, meta, [])


def test_a_kind_with_fewer_samples_in_the_log_than_published_is_reported_missing_by_how_many() -> None:
    inf = _info({"control": 1600, "thrusters": 1591, "can": 36800}, '{"control": 1600, "thrusters": 1600}')
    t = telemetry_received(inf)
    assert t == {"control": (1600, 1600), "thrusters": (1591, 1600)}  # only what the vehicle published
    line = summary_line(t)
    assert line.startswith("MISSING thrusters 9 of 1600") and "control" not in line


def test_a_kind_the_log_lacks_altogether_counts_every_sample_missing() -> None:
    t = telemetry_received(_info({"control": 10}, '{"control": 10, "events": 3}'))
    assert t == {"control": (10, 10), "events": (0, 3)}
    assert "events 3 of 3" in summary_line(t)


def test_a_complete_log_says_so_with_the_number_of_samples() -> None:
    t = telemetry_received(_info({"control": 10, "mode": 11}, '{"control": 10, "mode": 11}'))
    assert summary_line(t) == "every sample the vehicle published is in the log (21)"


def test_a_log_without_the_count_has_no_telemetry_verdict() -> None:
    assert telemetry_received(_info({"control": 10}, None)) is None


def test_a_malformed_count_is_an_error_naming_the_file() -> None:
    with pytest.raises(LogError, match="run.mcap: run_end telemetry_published"):
        telemetry_received(_info({"control": 10}, "[1, 2"))
