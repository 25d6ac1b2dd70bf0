"""export-can: CanFrame channel -> ASC / BLF / canutils .log with python-can's writers, read back equal."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import can
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool
from google.protobuf.message_factory import GetMessageClass

from drivers import logread
from drivers.cli import main
from drivers.recorder import Recorder
from hil.errors import LogError
from hil.perf_log import bench_message_class

T0 = 1_765_000_000_000_000_000


def _can_frame_class() -> type:
    """Stand-in for drivers/proto/can.proto's snorkel.CanFrame (same fields), independent of it."""
    F = descriptor_pb2.FieldDescriptorProto
    fdp = descriptor_pb2.FileDescriptorProto(name="test_can.proto", package="snorkeltest", syntax="proto3")
    m = fdp.message_type.add(name="CanFrame")
    entry = m.nested_type.add(name="DecodedEntry")
    entry.options.map_entry = True
    entry.field.add(name="key", number=1, type=F.TYPE_STRING, label=F.LABEL_OPTIONAL)
    entry.field.add(name="value", number=2, type=F.TYPE_DOUBLE, label=F.LABEL_OPTIONAL)
    for i, (n, t) in enumerate(
        [
            ("stamp_ns", F.TYPE_INT64),
            ("arbitration_id", F.TYPE_UINT32),
            ("data", F.TYPE_BYTES),
            ("direction", F.TYPE_STRING),
            ("bus", F.TYPE_STRING),
        ],
        start=1,
    ):
        m.field.add(name=n, number=i, type=t, label=F.LABEL_OPTIONAL)
    m.field.add(
        name="decoded",
        number=6,
        type=F.TYPE_MESSAGE,
        label=F.LABEL_REPEATED,
        type_name=".snorkeltest.CanFrame.DecodedEntry",
    )
    m.field.add(name="message_name", number=7, type=F.TYPE_STRING, label=F.LABEL_OPTIONAL)
    m.field.add(name="is_extended_id", number=8, type=F.TYPE_BOOL, label=F.LABEL_OPTIONAL)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(fdp)
    return GetMessageClass(pool.FindMessageTypeByName("snorkeltest.CanFrame"))


CanFrame = _can_frame_class()


def _frames() -> list:
    out = []
    for i in range(200):
        ext = i % 10 == 9
        arb = (0x18FF0000 + i) if ext else (0x180 + i % 0x40)
        f = CanFrame(
            stamp_ns=T0 + i * 2_000_000 + 123_000,
            arbitration_id=arb,
            data=bytes((i + k) % 256 for k in range(i % 9)),
            direction="tx" if i % 4 == 0 else "rx",
            bus="vcan0",
            message_name="DEPTH",
            is_extended_id=ext,
        )
        f.decoded["depth_m"] = i * 0.01
        out.append(f)
    return out


@pytest.fixture(scope="module")
def log(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("can") / "run.mcap"
    with Recorder(path) as rec:
        for i, f in enumerate(_frames()):
            rec.write("snorkel/v1/can", f, f.stamp_ns + 5000)
            if i % 20 == 0:
                rec.write("snorkel/v1/nav", bench_message_class()(seq=i), f.stamp_ns)
    return path


@pytest.mark.parametrize("fmt", ["asc", "blf", "log"])
def test_export_round_trip(log: Path, tmp_path: Path, fmt: str) -> None:
    out = tmp_path / f"run.{fmt}"
    assert logread.export_can(log, fmt, out) == 200
    back = list(can.LogReader(str(out)))
    frames = _frames()
    assert len(back) == len(frames)
    t_first = back[0].timestamp
    for f, m in zip(frames, back):
        assert m.arbitration_id == f.arbitration_id
        assert m.is_extended_id == f.is_extended_id
        assert bytes(m.data) == f.data and m.dlc == len(f.data)
        assert m.is_rx == (f.direction == "rx")
        # ASC stores times relative to its start; compare offsets from the first frame
        assert abs((m.timestamp - t_first) - (f.stamp_ns - frames[0].stamp_ns) / 1e9) < 2e-5
    if fmt in ("blf", "log"):  # absolute time kept
        assert abs(back[0].timestamp - frames[0].stamp_ns / 1e9) < 1e-5


def test_exported_log_replays_with_can_player(log: Path, tmp_path: Path) -> None:
    out = tmp_path / "run.log"
    logread.export_can(log, "log", out)
    r = subprocess.run(
        [sys.executable, "-m", "can.player", "-i", "virtual", "-c", "replay", "--ignore-timestamps", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr


def test_cli_export_can_and_errors(log: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "x.blf"
    assert main(["log", "export-can", str(log), str(out)]) == 0
    assert "200 CAN frames (blf)" in capsys.readouterr().out
    assert len(list(can.LogReader(str(out)))) == 200
    nav_only = tmp_path / "nav.mcap"
    with Recorder(nav_only) as rec:
        rec.write("snorkel/v1/nav", bench_message_class()(seq=1), T0)
    with pytest.raises(LogError, match="no CanFrame channel"):
        logread.export_can(nav_only, "asc", tmp_path / "y.asc")
    assert main(["log", "export-can", str(nav_only), str(tmp_path / "y.asc")]) == 1  # runtime: the log lacks it
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "nav.mcap: no CanFrame channel" in err
