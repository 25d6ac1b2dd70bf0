"""Issue 12: replay re-runs the vehicle software (the bench's own loop and object) on a recorded
log's CAN inputs and compares every frame it sends with the recorded one.

Two paper scenarios are recorded in lockstep here (AFSM on 5.1 square, PI on 5.3 square); the
others are the documented command in docs/replay.md ("Every paper scenario").  Recorded frames
are counted with the mcap library, not with our reader.
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_bus_rig import TRANSPORT, needs_bus  # noqa: E402
from test_log_run import cli  # noqa: E402

RUNS = {"afsm": ("paper-5.1-square", "afsm"), "pi": ("paper-5.3-square", "pi")}


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> dict[str, Path]:
    from test_bus_rig import CAN_NS_OK

    if not CAN_NS_OK:
        pytest.skip("needs vcan0, or root + unshare + ip for a private namespace")
    d = tmp_path_factory.mktemp("replay")
    out = {}
    for key, (scen, ctl) in RUNS.items():
        log = d / f"{key}.mcap"
        p = cli("run", scen, "--controller", ctl, "--transport", "lockstep", "--bus", TRANSPORT, "--log", str(log))
        assert p.returncode == 0, p.stderr
        out[key] = log
    return out


@pytest.mark.hil
@needs_bus
def test_replay_never_imports_the_plant(logs) -> None:
    """Replay is vehicle software: replaying a whole log loads no plant, world or sensor model."""
    import subprocess

    from test_bus_rig import ENV, ROOT

    code = (
        f"import sys; from hil.replay.engine import replay_one; r = replay_one({str(logs['pi'])!r}); "
        "print(r.steps, sorted(m for m in ('hil.plant', 'hil.world', 'hil.sensors') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, cwd=ROOT, check=True)
    assert out.stdout.strip() == "1600 []", out.stdout + out.stderr


def recorded_tx(path: Path) -> list[tuple[int, bytes]]:
    """The frames the recorded vehicle sent, through the mcap library only."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        return [
            (m.arbitration_id, bytes(m.data))
            for _, ch, _, m in r.iter_decoded_messages()
            if ch.topic.endswith("/can") and m.direction == "tx"
        ]


def replay_cli(*args: str) -> tuple[int, str, str]:
    from drivers.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(["replay", *args])
    return rc, out.getvalue(), err.getvalue()


@pytest.mark.hil
@needs_bus
@pytest.mark.parametrize("key", sorted(RUNS))
def test_lockstep_log_replays_with_zero_mismatches_comparing_every_frame_the_vehicle_sent(logs, key) -> None:
    rc, out, err = replay_cli(str(logs[key]), "--json")
    assert rc == 0, (out, err)
    r = json.loads(out)
    sent = recorded_tx(logs[key])
    assert r["mismatches"] == 0 and r["first_divergence"] is None and r["exact"]
    assert r["steps"] == 1600 and r["frames_compared"] == len(sent)
    assert len(sent) >= 5 * 1600  # 4 setpoints + 1 heartbeat per step, plus the boot heartbeats
    assert r["realtime_factor"] > 1.0 and set(r) >= {
        "log",
        "steps",
        "frames_compared",
        "mismatches",
        "first_divergence",
        "wall_s",
        "realtime_factor",
    }


@pytest.mark.hil
@needs_bus
def test_changed_afsm_constant_diverges_at_the_first_step_whose_setpoint_changed(logs) -> None:
    from drivers.can_codec import CanCodec
    from hil.replay.engine import ReplayResult, replay_one

    codec = CanCodec()
    same: ReplayResult = replay_one(logs["afsm"], sets=["adaptation.yaw.r1=10.0"])  # the recorded value
    assert same.what_if and same.mismatches == 0
    r: ReplayResult = replay_one(logs["afsm"], sets=["adaptation.yaw.r1=2.5"])
    assert r.mismatches > 0 and r.steps == 1600 and r.what_if
    # the first step whose quantised setpoints differ from the recorded ones
    rep = list(zip(*(r.record.control_cols[f"setpoint{i}"] for i in range(4))))
    names = [f"THR_SETPOINT_{n}" for n in ("PORT", "STBD", "VFWD", "VAFT")]

    def q(i: int, v: float) -> float:
        return codec.quantise(names[i], {"thrust_setpoint_N": v, "step": 0})["thrust_setpoint_N"]

    first = next(
        k for k, (a, b) in enumerate(zip(r.recorded_setpoints, rep)) if any(q(i, a[i]) != q(i, b[i]) for i in range(4))
    )
    d = r.first_divergence
    assert d is not None and d.step == first and d.message.startswith("THR_SETPOINT")
    assert d.signal == "thrust_setpoint_N" and d.recorded != d.replayed
    rc, out, _ = replay_cli(str(logs["afsm"]), "--set", "adaptation.yaw.r1=2.5", "--json")
    assert rc == 0 and json.loads(out)["open_loop"] and json.loads(out)["first_divergence"]["step"] == first


@pytest.mark.hil
@needs_bus
def test_what_if_out_mcap_has_replayed_beside_recorded_setpoints_for_review(logs, tmp_path) -> None:
    from station.review import load_review_data

    out = tmp_path / "whatif.mcap"
    rc, _, err = replay_cli(str(logs["afsm"]), "--controller", "pi", "--out", str(out))
    assert rc == 0, err
    data = load_review_data(out)
    for n in ("port", "stbd", "vfwd", "vaft"):
        rec, rep = data.series[f"/thrust/{n}/setpoint"], data.series[f"/thrust/{n}/setpoint_replayed"]
        assert len(rec.val) == len(rep.val) == 1600
    assert data.series["/afsm/yaw/f_hat_replayed"].val and data.metadata["replay"]["open_loop"] == "true"


@pytest.mark.hil
@needs_bus
@pytest.mark.parametrize("fmt", ["asc", "blf"])
def test_exported_can_log_replayed_with_scenario_gives_the_mcap_setpoints(logs, tmp_path, fmt) -> None:
    from hil.replay.engine import replay_one

    can_log = tmp_path / f"run.{fmt}"
    p = cli("log", "export-can", str(logs["afsm"]), str(can_log))
    assert p.returncode == 0, p.stderr
    a = replay_one(logs["afsm"])
    b = replay_one(can_log, scenario="paper-5.1-square", controller="afsm")
    assert b.verdict == "matched" and not b.exact and b.mismatches == 0
    for i in range(4):
        assert b.record.control_cols[f"setpoint{i}"] == a.record.control_cols[f"setpoint{i}"]
    rc, _, err = replay_cli(str(can_log))  # a CAN log names no scenario
    assert rc == 2 and "--scenario" in err


@pytest.mark.hil
@needs_bus
def test_check_dir_prints_one_line_per_log_and_fails_on_a_mismatch(logs, tmp_path) -> None:
    import shutil

    from drivers import logread
    from drivers.recorder import Recorder

    golden = tmp_path / "golden"
    golden.mkdir()
    shutil.copy(logs["pi"], golden / "good.mcap")
    rc, out, _ = replay_cli("--check", str(golden))
    assert rc == 0 and out.count("OK") == 1
    # a copy whose recorded vehicle sent one different setpoint at step 700
    inf = logread.info(logs["pi"])
    rec = Recorder(golden / "changed.mcap", metadata=inf.metadata)
    changed = 0
    for m in logread.iter_messages(logs["pi"]):
        f = m.message
        if (
            m.topic.endswith("/can")
            and f.direction == "tx"
            and f.message_name == "THR_SETPOINT_PORT"
            and f.decoded["step"] == 700
        ):
            f.data = bytes([f.data[0] ^ 1]) + f.data[1:]
            changed += 1
        rec.write(m.topic, f, m.log_time_ns, m.publish_time_ns, m.sequence)
    for name, blob in logread.attachments(logs["pi"]).items():
        rec.add_attachment(name, blob, "application/toml")
    rec.close()
    assert changed == 1
    rc, out, _ = replay_cli("--check", str(golden))
    lines = out.strip().splitlines()
    assert rc == 1 and len(lines) == 3
    assert lines[0].startswith("MISMATCH") and "changed.mcap" in lines[0] and "step 700" in lines[0]
    assert lines[1].startswith("OK") and "good.mcap" in lines[1]


@pytest.mark.hil
@needs_bus
def test_recovered_half_log_replays_to_where_it_ends_and_is_not_called_exact(logs, tmp_path) -> None:
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(logs["pi"].read_bytes()[: logs["pi"].stat().st_size // 2])
    rc, _, err = replay_cli(str(cut))
    assert rc == 1 and "truncated or damaged" in err and "log recover" in err
    p = cli("log", "recover", str(cut), "-o", str(tmp_path / "rec.mcap"))
    assert p.returncode == 0, p.stderr
    rc, out, _ = replay_cli(str(tmp_path / "rec.mcap"), "--json")
    r = json.loads(out)
    assert rc == 1 and not r["exact"] and r["mismatches"] == 0 and 100 < r["steps"] < 1600
    assert any(f"ends after step {r['steps'] - 1} of 1600" in n for n in r["notes"])


def test_bad_logs_get_one_line_errors_naming_the_problem(tmp_path) -> None:
    from drivers.proto import telemetry_pb2 as T
    from drivers.recorder import Recorder

    (tmp_path / "text.mcap").write_text("hello")
    (tmp_path / "empty.mcap").write_bytes(b"")
    good = tmp_path / "nocan.mcap"
    rec = Recorder(good)
    rec.write("snorkel/x/control", T.Control(stamp_ns=1, sim_time_s=0.0, step=0), 1, 1)
    rec.close()
    (tmp_path / "cut.mcap").write_bytes(good.read_bytes()[:-40])
    (tmp_path / "junk.blf").write_bytes(b"\x00garbage" * 10)
    (tmp_path / "junk.asc").write_text("date Mon\nnot a frame line\n")
    cases = {
        "text.mcap": "not an MCAP file",
        "empty.mcap": "empty file",
        "nocan.mcap": "no CanFrame channel",
        "cut.mcap": "truncated or damaged",
        "junk.blf": "not a readable blf",
        "junk.asc": "no CAN frames",
        "missing.mcap": "no such file",
    }
    for name, what in cases.items():
        rc, out, err = replay_cli(str(tmp_path / name), "--scenario", "paper-5.1-square")
        assert rc == 1, (name, err)
        assert len(err.strip().splitlines()) == 1 and what in err and name in err and "Traceback" not in err, err
    rc, _, err = replay_cli(str(tmp_path / "text.mcap"), "--set", "adaptation.yaw.nope=1")
    assert rc == 2 and "adaptation.yaw.nope" in err
    rc, _, err = replay_cli(str(tmp_path / "text.mcap"), "--set", "adaptation.yaw.r1")
    assert rc == 2 and "KEY=VALUE" in err
    rc, _, err = replay_cli(str(tmp_path / "text.mcap"), "--out", str(tmp_path / "text.mcap"))
    assert rc == 2 and "is the log being replayed" in err and (tmp_path / "text.mcap").read_text() == "hello"
    rc, _, err = replay_cli()
    assert rc == 2 and "LOG is required" in err


def test_lean_reader_yields_what_the_mcap_reader_yields(tmp_path) -> None:
    """drivers.logread.iter_lean (chunks cut with struct) against mcap's reader, over many chunks."""
    from drivers import logread
    from drivers.proto import can_pb2
    from drivers.proto import telemetry_pb2 as T
    from drivers.recorder import Recorder

    path = tmp_path / "many.mcap"
    rec = Recorder(path, chunk_size=4096)
    for k in range(3000):
        rec.write(
            "snorkel/x/can",
            can_pb2.CanFrame(
                stamp_ns=k, arbitration_id=0x180 + k % 9, data=bytes([k % 256] * 8), direction="rx" if k % 3 else "tx"
            ),
            10 * k,
            10 * k,
            k + 1,
        )
        if k % 10 == 0:
            rec.write("snorkel/x/control", T.Control(stamp_ns=k, sim_time_s=k * 0.1, step=k), 10 * k, 10 * k)
    rec.close()
    topics = ["snorkel/x/can"]
    a = [
        (m.topic, m.sequence, m.log_time_ns, m.publish_time_ns, m.message.SerializeToString())
        for m in logread.iter_messages(path, topics, log_time_order=False)
    ]
    b = [
        (m.topic, m.sequence, m.log_time_ns, m.publish_time_ns, m.message.SerializeToString())
        for m in logread.iter_lean(path, topics)
    ]
    assert len(a) == 3000 and a == b


@pytest.mark.hil
@needs_bus
def test_lockstep_log_replays_exact_from_its_input_record_and_on_the_sync_trigger_alike(logs, tmp_path) -> None:
    """Both ways of driving the software agree on a lockstep log: from the vehicle's own input
    record, and, that record removed as if never written, through the vehicle's loop on SYNC."""
    from fixtures_log import copy_log

    rc, out, _ = replay_cli(str(logs["afsm"]), "--json")
    a = json.loads(out)
    sync = tmp_path / "no-input-record.mcap"
    assert copy_log(logs["afsm"], sync, lambda t, s, i: not t.endswith("/vehicle_input"), renumber=True) == 1600
    rc2, out2, _ = replay_cli(str(sync), "--json")
    b = json.loads(out2)
    assert a["driven_by"] == "input record" and a["input_record"]["sync_steps"] == 1600
    assert b["driven_by"] == "sync" and b["gaps"] == []
    assert rc == rc2 == 0 and a["verdict"] == b["verdict"] == "exact"
    assert a["frames_compared"] == b["frames_compared"] == a["frames_recorded_tx"] and a["mismatches"] == 0
