"""Rerun's own MCAP loader (`rerun mcap convert`) decodes our protobuf channels into field columns."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from drivers.recorder import Recorder
from hil.perf_log import bench_message_class

RERUN = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
Sample = bench_message_class()
T0 = 1_765_000_000_000_000_000

pytestmark = pytest.mark.skipif(RERUN is None, reason="rerun CLI not installed")


def test_rerun_mcap_convert_yields_decoded_fields(tmp_path: Path) -> None:
    rr = pytest.importorskip("rerun")
    log = tmp_path / "run.mcap"
    with Recorder(log, {"run": {"seed": "5"}}) as rec:
        for i in range(200):
            rec.write("/snorkel/v1/nav", Sample(seq=i, yaw=i * 0.01, name="ekf"), T0 + i * 10_000_000)
    rrd = tmp_path / "run.rrd"
    env = dict(os.environ, RERUN_ANALYTICS="0")  # no first-run banner / telemetry in CI
    r = subprocess.run(
        [RERUN, "mcap", "convert", str(log), "-o", str(rrd)], capture_output=True, text=True, timeout=120, env=env
    )
    assert r.returncode == 0, r.stderr
    column = "/snorkel/v1/nav:snorkel.bench.Sample:message"
    with rr.server.Server(datasets={"d": [str(rrd)]}) as srv:
        client = srv.client()  # keep the client alive while the dataframe is evaluated
        df = client.get_dataset("d").reader(index="message_log_time")
        assert column in df.schema().names
        table = df.select("message_log_time", column).to_arrow_table()
    rows = [(t, v[0]) for t, v in zip(table.column(0).to_pylist(), table.column(1).to_pylist()) if v]
    assert len(rows) == 200
    field_names = set(rows[0][1])
    assert {"stamp_ns", "seq", "name", "x", "yaw"} <= field_names  # decoded fields, not a blob
    rows.sort(key=lambda r: r[0])
    assert [v["seq"] for _, v in rows] == list(range(200))
    assert [v["yaw"] for _, v in rows] == pytest.approx([i * 0.01 for i in range(200)])
    assert {v["name"] for _, v in rows} == {"ekf"}
