"""`snorkel-hil review`: the .rrd read back through Rerun's own API matches the MCAP."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fixtures_log import run_log, topic

from drivers import logread
from drivers.cli import main
from hil.errors import LogError
from station.review import has_display, load_review_data, review

rr = pytest.importorskip("rerun")
RERUN = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")


def _read(rrd: Path, *columns: str, index: str = "sim_time") -> dict[str, list]:
    with rr.server.Server(datasets={"d": [str(rrd)]}) as srv:
        client = srv.client()  # keep alive while the dataframe is evaluated
        df = client.get_dataset("d").reader(index=index)
        names = df.schema().names
        for c in columns:
            assert c in names, (c, [n for n in names if c.split(":")[0] in n])
        table = df.select(index, *columns).to_arrow_table()
    out = {index: table.column(0).to_pylist()}
    for i, c in enumerate(columns, 1):
        out[c] = table.column(i).to_pylist()
    return out


@pytest.fixture(scope="module")
def reviewed(tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp("review")
    run = run_log(folder, 30.0)
    res = review(run.path, folder / "out.rrd", spawn=False)
    return run, res


def test_yaw_reference_in_rrd_equals_the_mcap(reviewed) -> None:
    run, res = reviewed
    assert res.rrd and Path(res.rrd).stat().st_size > 0 and not res.spawned
    # the MCAP's yaw reference, read independently of station.review
    mcap = [
        (m.message.sim_time_s, next(d.reference_position for d in m.message.dofs if d.dof == "yaw"))
        for m in logread.iter_messages(run.path, [topic("control")])
    ]
    col = "/dof/yaw/reference:Scalars:scalars"
    got = _read(Path(res.rrd), col)
    rows = sorted(
        (t.total_seconds() if hasattr(t, "total_seconds") else t / 1e9, v[0])
        for t, v in zip(got["sim_time"], got[col])
        if v
    )
    assert len(rows) == len(mcap) == len(run.t)
    assert [t for t, _ in rows] == pytest.approx([t for t, _ in mcap], abs=1e-9)
    assert [v for _, v in rows] == [v for _, v in mcap]  # float64 round trip, exact


def test_rrd_holds_every_view_and_verifies(reviewed) -> None:
    run, res = reviewed
    cols = (
        "/dof/heave/true:Scalars:scalars",
        "/thrust/limit/max:Scalars:scalars",
        "/thrust/stbd/setpoint:Scalars:scalars",
        "/afsm/yaw/theta_f_norm:Scalars:scalars",
        "/nodes/heartbeat_age_s/dvl:Scalars:scalars",
        "/bus/load_percent:Scalars:scalars",
        "/link/telemetry_gap_s:Scalars:scalars",
        "/events/log:TextLog:text",
        "/tank/vehicle:Transform3D:translation",
    )
    got = _read(Path(res.rrd), *cols)
    lim = [v[0] for v in got["/thrust/limit/max:Scalars:scalars"] if v]
    assert lim == pytest.approx([run.thrust_max_N, run.thrust_max_N])
    heave = [v[0] for v in got["/dof/heave/true:Scalars:scalars"] if v]
    assert heave == pytest.approx(list(run.true_pos["heave"]))
    tr = np.array([v[0] for v in got["/tank/vehicle:Transform3D:translation"] if v])
    assert tr.shape == (len(run.t), 3) and tr[:, 2] == pytest.approx(run.true_pos["heave"])
    texts = [x for v in got["/events/log:TextLog:text"] if v for x in v]
    assert any("dvl heartbeat late" in x for x in texts) and any("run finished" in x for x in texts)
    if RERUN is not None:
        r = subprocess.run(
            [RERUN, "rrd", "verify", res.rrd],
            capture_output=True,
            text=True,
            timeout=120,
            env=dict(os.environ, RERUN_ANALYTICS="0"),
        )
        assert r.returncode == 0, r.stderr


def test_missing_control_channel_is_a_clear_error(tmp_path: Path) -> None:
    run = run_log(tmp_path, 3.0, omit=("control",))
    with pytest.raises(
        LogError,
        match=r"no snorkel\.Control channel .*snorkel/<vehicle-id>/control.*channels "
        r"present: .*snorkel/fixture-7/truth",
    ):
        review(run.path, tmp_path / "x.rrd", spawn=False)
    assert not (tmp_path / "x.rrd").exists()


def test_missing_optional_channels_are_noted(tmp_path: Path) -> None:
    run = run_log(tmp_path, 3.0, omit=("truth", "nodes", "can"), run_metadata={})
    data = load_review_data(run.path)
    assert any("snorkel.TruthState" in n for n in data.notes) and any("snorkel.NodeHealth" in n for n in data.notes)
    assert not data.pose and "/dof/yaw/true" not in data.series


def test_no_limit_lines_when_the_log_states_no_thrust_limit(tmp_path: Path) -> None:
    """The review knows the limit only from the log, never from hil's configs."""
    from drivers.recorder import Recorder

    src = run_log(tmp_path, 2.0)
    dst = tmp_path / "nolimit.mcap"
    from drivers import proto

    with Recorder(dst, {"run": {"scenario": "x"}}) as rec:
        for m in logread.iter_messages(src.path):
            cls = getattr(proto, m.schema_name.split(".")[-1])
            rec.write(m.topic, cls.FromString(m.message.SerializeToString()), m.log_time_ns)
    data = load_review_data(dst)
    assert data.thrust_max_N is None and "no limit lines" in " ".join(data.notes)
    res = review(dst, tmp_path / "nolimit.rrd", spawn=False)
    with rr.server.Server(datasets={"d": [str(res.rrd)]}) as srv:
        names = srv.client().get_dataset("d").reader(index="sim_time").schema().names
    assert any(n.startswith("/thrust/stbd/") for n in names)
    assert not any(n.startswith("/thrust/limit/") for n in names), names


def test_the_tank_in_3d_is_the_one_of_the_logs_attached_vehicle_config(tmp_path: Path) -> None:
    """The review draws the tank the run's attached configs/vehicle.toml describes (a 1.5 m radius
    here, not the paper's 0.9 m), and no walls, with a note, when the log has no such attachment."""
    from hil.config import CONFIG_DIR

    text = (CONFIG_DIR / "vehicle.toml").read_text().replace("radius_m = 0.9", "radius_m = 1.5")
    assert "radius_m = 1.5" in text
    wide = run_log(tmp_path, 2.0, name="wide.mcap", vehicle_toml=text.encode())
    data = load_review_data(wide.path)
    assert data.tank is not None
    assert data.tank.radius_m == pytest.approx(1.5) and data.tank.depth_m == pytest.approx(2.0)
    assert data.tank.vehicle_size_m == pytest.approx((0.7, 0.5, 0.5))
    bare = run_log(tmp_path, 2.0, name="bare.mcap", vehicle_toml=b"")
    data = load_review_data(bare.path)
    assert data.tank is None and any("no tank walls" in n for n in data.notes)
    for run, walls in ((wide, True), (bare, False)):
        res = review(run.path, tmp_path / (Path(run.path).stem + ".rrd"), spawn=False)
        with rr.server.Server(datasets={"d": [str(res.rrd)]}) as srv:
            names = srv.client().get_dataset("d").reader(index="log_time").schema().names
        assert any(n.startswith("/tank/walls:") for n in names) == walls, names


def test_display_detection() -> None:
    assert not has_display({})
    assert has_display({"DISPLAY": ":0"}) and has_display({"WAYLAND_DISPLAY": "wayland-0"})
    assert not has_display({"DISPLAY": ""})


def test_cli_writes_default_rrd_next_to_the_log(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    run = run_log(tmp_path, 2.0)
    monkeypatch.setenv("DISPLAY", ":99")  # a display, but --no-spawn wins
    assert main(["review", run.path, "--no-spawn"]) == 0
    assert (tmp_path / "run.rrd").stat().st_size > 0
    assert "run.rrd" in capsys.readouterr().out
    monkeypatch.delenv("DISPLAY")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    (tmp_path / "run.rrd").unlink()
    assert main(["review", run.path]) == 0  # no display: writes the .rrd
    assert (tmp_path / "run.rrd").exists()
    assert main(["review", str(tmp_path / "missing.mcap")]) == 1
    assert "no such file" in capsys.readouterr().err


def test_damaged_log_is_reviewed_with_a_note(tmp_path: Path) -> None:
    run = run_log(tmp_path, 10.0)
    data = Path(run.path).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])  # killed recorder: no summary, no footer
    res = review(cut, tmp_path / "cut.rrd", spawn=False)
    assert any("damaged" in n for n in res.notes)
    assert 0 < res.counts["control"] <= len(run.t) and Path(res.rrd).stat().st_size > 0
