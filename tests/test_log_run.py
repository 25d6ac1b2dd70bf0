"""Issue 6 end to end: real runs (`run --log`, `bench --headless`) recorded to MCAP and read back
with the mcap library (not our reader): every channel, counts, decoded values, the metrics
recomputed from the log equal `run --json`, the live telemetry equals the logged one, the
vehicle never subscribes to the truth, failures of the log do not stop the run, kill -9.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_bus_rig import ENV, ROOT, TRANSPORT, needs_bus, rig, rig_main, snorkel  # noqa: E402

SCEN = "paper-5.1-square"  # 160 s at a 0.1 s control period: 1600 control instants
N = 1600
EVERY_STEP = ("control", "state", "thrusters", "nodes", "mode", "truth")
RERUN = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")


def cli(*args: str, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run(snorkel() + list(args), capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=timeout)


def read_mcap(path: Path) -> dict:
    """Everything in the file, through the mcap library and mcap-protobuf-support only."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    by_kind: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            kind = channel.topic.rsplit("/", 1)[-1]
            by_kind.setdefault(kind, []).append((schema.name, message.log_time, message.data, decoded))
        f.seek(0)
        reader = make_reader(f)
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        attachments = {a.name: a.media_type for a in reader.iter_attachments()}
    return {
        "by_kind": by_kind,
        "metadata": metadata,
        "attachments": attachments,
        "topics": {c.topic for c in summary.channels.values()},
    }


def assert_same(a, b, path="") -> None:
    """Equal JSON objects, floats to 1e-9 (relative to max(1, |x|))."""
    if isinstance(a, float) or isinstance(b, float):
        assert isinstance(a, (int, float)) and isinstance(b, (int, float)), (path, a, b)
        assert math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9) or (math.isnan(a) and math.isnan(b)), (path, a, b)
    elif isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (path, sorted(a), sorted(b) if isinstance(b, dict) else b)
        for k in a:
            assert_same(a[k], b[k], f"{path}.{k}")
    else:
        assert a == b, (path, a, b)


def check_run_log(log: Path, result: dict, transport: str) -> dict:
    d = read_mcap(log)
    kinds = d["by_kind"]
    for k in (*EVERY_STEP, "can"):
        assert k in kinds, f"no {k} channel in {sorted(kinds)}"
    for k in EVERY_STEP:
        assert len(kinds[k]) == N, (k, len(kinds[k]))
    assert {s for s, *_ in kinds["truth"]} == {"snorkel.TruthState"}
    truth = [m for *_, m in kinds["truth"]]
    assert [round(m.sim_time_s * 10) for m in truth] == list(range(N))  # every control instant
    assert all(m.sim_time_s == k * 0.1 for k, m in enumerate(truth))  # float64 simulated time, exact
    assert truth[-1].surge_distance_m != 0.0 and len(truth[-1].prop_speed_rad_s) == 4
    assert list(truth[0].thruster_names) == ["port", "stbd", "vfwd", "vaft"] and set(truth[0].contact) == {
        "surface",
        "floor",
        "wall",
    }
    control = [m for *_, m in kinds["control"]]
    assert [m.step for m in control] == list(range(N))
    assert {x.dof for x in control[0].dofs} == {"surge", "heave", "yaw"}
    frames = [m for *_, m in kinds["can"]]
    assert {f.direction for f in frames} == {"rx", "tx"}
    tx = [f for f in frames if f.direction == "tx" and f.message_name.startswith("THR_SETPOINT")]
    assert len(tx) == 4 * N, len(tx)  # every setpoint the vehicle sent
    assert all(f.data and f.decoded for f in tx)
    md = d["metadata"]
    assert {"run", "run_end", "truth_profile", "versions", "git", "configs", "scenario"} <= set(md)
    run = md["run"]
    assert run["transport"] == transport and run["scenario"] == SCEN and run["seed"] == str(result["seed"])
    assert {f"position_kind_{x}" for x in ("surge", "heave", "yaw")} <= set(run)
    assert float(md["run_end"]["wall_s"]) == result["wall_s"]
    assert md["versions"]["python"] == sys.version.split()[0] and md["git"]["revision"]
    assert md["truth_profile"]["name"] == result["plant"]
    assert {
        "configs/vehicle.toml",
        "configs/thrusters.toml",
        "configs/controllers.toml",
        "configs/sensors.toml",
        f"configs/scenarios/{SCEN}.toml",
        "configs/plants/tank.toml",
    } <= set(d["attachments"])
    assert d["attachments"]["configs/vehicle.toml"] == "application/toml"
    return d


def metrics_equal_run_json(log: Path, result: dict) -> None:
    p = cli("log", "metrics", str(log), "--json")
    assert p.returncode == 0, p.stderr
    assert "warning" not in p.stderr, p.stderr  # nothing approximated or assumed
    recomputed = json.loads(p.stdout)
    # phases: wall clock; steps_run: the bench's count, checked through sim_s (= steps x period)
    extra = {k: v for k, v in result.items() if k in ("processes", "log", "recorded", "phases_s", "steps_run")}
    assert_same({k: v for k, v in result.items() if k not in extra}, recomputed)


# ---------------------------------------------------------------------------------- inproc


@pytest.fixture(scope="module")
def inproc_log(tmp_path_factory) -> tuple[Path, dict]:
    log = tmp_path_factory.mktemp("inproc") / "run.mcap"
    p = cli("run", SCEN, "--log", str(log), "--json")
    assert p.returncode == 0, p.stderr
    return log, json.loads(p.stdout)


def test_inproc_log_holds_every_channel_and_its_metrics(inproc_log) -> None:
    log, result = inproc_log
    check_run_log(log, result, "inproc")
    metrics_equal_run_json(log, result)


def test_inproc_log_exports_its_can_frames(inproc_log, tmp_path: Path) -> None:
    log, _ = inproc_log
    d = read_mcap(log)
    p = cli("log", "export-can", str(log), str(tmp_path / "run.blf"))
    assert p.returncode == 0, p.stderr
    import can

    with can.BLFReader(str(tmp_path / "run.blf")) as r:
        msgs = list(r)
    assert len(msgs) == len(d["by_kind"]["can"])
    first = d["by_kind"]["can"][0][3]
    assert msgs[0].arbitration_id == first.arbitration_id and bytes(msgs[0].data) == first.data


@pytest.mark.skipif(RERUN is None, reason="rerun CLI not installed")
def test_rerun_mcap_convert_decodes_the_run_log(inproc_log, tmp_path: Path) -> None:
    rr = pytest.importorskip("rerun")
    log, _ = inproc_log
    vid = read_mcap(log)["metadata"]["run"]["vehicle_id"]
    rrd = tmp_path / "run.rrd"
    p = subprocess.run(
        [RERUN, "mcap", "convert", str(log), "-o", str(rrd)],
        capture_output=True,
        text=True,
        timeout=180,
        env=dict(os.environ, RERUN_ANALYTICS="0"),
    )
    assert p.returncode == 0, p.stderr
    want = {
        "control": ("snorkel.Control", {"sim_time_s", "step", "dofs"}),
        "thrusters": ("snorkel.Thrusters", {"sim_time_s", "thrusters"}),
        "state": ("snorkel.VehicleState", {"depth_m", "heading_rad", "u_m_s"}),
        "truth": ("snorkel.TruthState", {"sim_time_s", "surge_distance_m", "yaw_unwrapped_rad"}),
    }
    with rr.server.Server(datasets={"d": [str(rrd)]}) as srv:
        client = srv.client()
        df = client.get_dataset("d").reader(index="message_log_time")
        names = set(df.schema().names)
        for kind, (schema, fields) in want.items():
            col = f"/snorkel/{vid}/{kind}:{schema}:message"
            col = col if col in names else col.lstrip("/")
            assert col in names, (col, sorted(n for n in names if kind in n))
            table = df.select("message_log_time", col).to_arrow_table()
            rows = [v[0] for v in table.column(1).to_pylist() if v]
            assert len(rows) == N, (kind, len(rows))
            assert fields <= set(rows[0]), (kind, sorted(rows[0]))
            if kind == "truth":
                assert sorted(r["sim_time_s"] for r in rows)[-1] == pytest.approx((N - 1) * 0.1)


@pytest.mark.parametrize("where", ["not-a-folder", "dev-full"])
def test_an_unwritable_log_is_reported_and_the_run_completes(tmp_path: Path, where: str) -> None:
    (tmp_path / "file").write_text("x")
    path = str(tmp_path / "file" / "run.mcap") if where == "not-a-folder" else "/dev/full"
    p = cli("run", SCEN, "--log", path, "--json")
    assert p.returncode == 1, p.stderr  # the log failed ...
    assert json.loads(p.stdout)["sim_s"] == 160.0  # ... the run did not
    lines = [x for x in p.stderr.splitlines() if x.startswith("error:")]
    assert len(lines) == 1 and path in lines[0] and "goes on" in lines[0], p.stderr


SMALL_FS_OK = (
    os.geteuid() == 0
    and shutil.which("unshare") is not None
    and subprocess.run(
        ["unshare", "-m", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt"], capture_output=True
    ).returncode
    == 0
)


@pytest.mark.skipif(not SMALL_FS_OK, reason="needs root and unshare -m to mount a small tmpfs")
@pytest.mark.parametrize("transport", ["inproc", "lockstep"])
def test_a_full_disk_mid_run_is_reported_and_the_run_completes(tmp_path: Path, transport: str) -> None:
    """The log fills a 300 kB tmpfs (private mount namespace) part way through the run."""
    if transport != "inproc" and not _bus_ok():
        pytest.skip("needs vcan0, or root + unshare + ip for a private namespace")
    mnt = tmp_path / "small"
    mnt.mkdir()
    run = " ".join(
        snorkel()
        + ["run", SCEN, "--transport", transport, "--bus", TRANSPORT, "--log", str(mnt / "run.mcap"), "--json"]
    )
    p = subprocess.run(
        ["unshare", "-m", "sh", "-c", f"mount -t tmpfs -o size=300k tmpfs {mnt} && {run}"],
        capture_output=True,
        text=True,
        env=ENV,
        cwd=ROOT,
        timeout=180,
    )
    assert p.returncode == 1, p.stderr
    assert json.loads(p.stdout)["sim_s"] == 160.0
    errors = [x for x in p.stderr.splitlines() if x.startswith("error:")]
    assert errors and "disk full" in errors[0] and "goes on" in errors[0], p.stderr


def test_the_vehicle_never_subscribes_to_the_truth() -> None:
    """Runtime: a truth publisher connected straight to a real VehicleLink session finds no
    matching subscriber (Zenoh matching status; it does find one as soon as a bench-side session
    subscribes, so the check can fail). Static: no vehicle-side module names the truth."""
    import zenoh
    from link_rig import wait_for

    from drivers.link import keys
    from drivers.link.config import LinkConfig, open_session
    from drivers.link.loopback import free_port, unique_vehicle_id
    from drivers.link.presence import PresenceWatcher
    from hil.vehicle_link import VehicleLink

    vid = unique_vehicle_id("truth")
    vehicle_ep, world_ep = f"tcp/127.0.0.1:{free_port()}", f"tcp/127.0.0.1:{free_port()}"
    link = VehicleLink(vid, vehicle_ep, False, 10.0, 0.1)
    world = open_session(LinkConfig("station", vid, listen=(world_ep,), connect=(vehicle_ep,)))
    try:
        assert PresenceWatcher(world, vid, "vehicle").wait(True, 10.0), "world never joined the vehicle"
        truth = world.declare_publisher(keys.key(vid, "truth"))
        control_probe = world.declare_subscriber(keys.key(vid, "control"), lambda s: None)
        time.sleep(1.0)  # declarations have long crossed the direct connection
        assert not truth.matching_status.matching, "a vehicle-side session subscribes to the truth"
        bench = open_session(LinkConfig("station", vid, connect=(world_ep,)))
        try:
            sub = bench.declare_subscriber(keys.key(vid, "truth"), lambda s: None)
            assert wait_for(lambda: truth.matching_status.matching, 5.0), "positive control: not seen"
            sub.undeclare()
            assert wait_for(lambda: not truth.matching_status.matching, 5.0)
        finally:
            bench.close()
        control_probe.undeclare()
        del zenoh
    finally:
        world.close()
        link.close()
    vehicle_side = [
        "hil/vehicle_link.py",
        "hil/vehicle.py",
        "hil/vehicle_inputs.py",
        "hil/autopilot.py",
        "hil/transport/vehicle_loop.py",
    ]
    for f in vehicle_side:
        text = (ROOT / f).read_text()
        for word in ("truth", "TruthState", "world.py", "hil.world"):
            assert word.lower() not in text.lower(), f"{f} mentions {word!r}"


def test_perf_suite_log_keys(tmp_path: Path) -> None:
    p = cli("perf", "--suite", "log", "--json", timeout=120)  # its own time budget: perf exits 1 past it
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    for k in ("recorder_msgs_per_s", "mcap_raw_msgs_per_s", "review_s_per_10min", "review_process_wall_s_per_10min"):
        assert out[k] > 0, k
    assert out["review_process_wall_s_per_10min"] > out["review_s_per_10min"]  # the process includes the review
    # issue 12: the input record's cost beside the CAN tap's, same run, same frames
    assert 0 < out["input_record_edge_us_per_step"] < out["can_tap_edge_us_per_step"]
    assert 0 < out["input_record_bytes_per_step"] < out["can_record_bytes_per_step"]


# ---------------------------------------------------------------------------------- over the bus


@pytest.fixture(scope="module")
def lockstep_log(tmp_path_factory) -> tuple[Path, dict]:
    if not _bus_ok():
        pytest.skip("needs vcan0, or root + unshare + ip for a private namespace")
    log = tmp_path_factory.mktemp("lockstep") / "run.mcap"
    p = cli("run", SCEN, "--transport", "lockstep", "--bus", TRANSPORT, "--log", str(log), "--json")
    assert p.returncode == 0, p.stderr
    return log, json.loads(p.stdout)


def _bus_ok() -> bool:
    from test_bus_rig import CAN_NS_OK

    return CAN_NS_OK


@pytest.mark.hil
@needs_bus
def test_lockstep_log_holds_every_channel_and_its_metrics(lockstep_log) -> None:
    log, result = lockstep_log
    check_run_log(log, result, f"lockstep-{TRANSPORT}")
    metrics_equal_run_json(log, result)
    assert not log.with_name("run.can.mcap").exists()  # joined into the run's log


@pytest.mark.hil
@needs_bus
def test_a_bus_run_log_says_how_much_of_the_vehicles_telemetry_it_holds(lockstep_log) -> None:
    from drivers import logread
    from hil.log_telemetry import telemetry_received

    log, _ = lockstep_log
    telemetry = telemetry_received(logread.info(log))
    assert telemetry is not None and {"control", "state", "thrusters", "nodes", "mode", "bus"} <= set(telemetry)
    for kind in ("control", "state", "thrusters", "nodes", "mode"):
        assert telemetry[kind][1] == N, (kind, telemetry[kind])  # published once a control step
    assert all(0 < in_log <= published for in_log, published in telemetry.values()), telemetry
    p = cli("log", "info", str(log))
    line = next(ln for ln in p.stdout.splitlines() if ln.strip().startswith("telemetry"))
    complete = all(a == b for a, b in telemetry.values())
    assert ("every sample the vehicle published is in the log" in line) == complete, line


@pytest.mark.hil
@needs_bus
def test_inproc_and_bus_logs_carry_the_same_messages(inproc_log, lockstep_log) -> None:
    """One reader serves all transports: same channels, same fields set, same values."""
    a, b = read_mcap(inproc_log[0])["by_kind"], read_mcap(lockstep_log[0])["by_kind"]

    def fields(rows) -> set[str]:  # every field set in any message (proto3 leaves zeros unset)
        out: set[str] = set()
        for *_, m in rows:
            out |= {f.name for f, _ in m.ListFields()}
            for sub in ("dofs", "thrusters", "nodes"):
                for x in getattr(m, sub, []) if sub in m.DESCRIPTOR.fields_by_name else []:
                    out |= {f"{sub}.{f.name}" for f, _ in x.ListFields()}
        return out

    for kind in EVERY_STEP:
        assert a[kind][0][0] == b[kind][0][0]
        # inproc ingests a step's frames at t_k + period, lockstep at (k+1) * period: heartbeat ages
        # of ~1e-17 s instead of exact zeros (unset in proto3)
        diff = (fields(a[kind]) ^ fields(b[kind])) - {"nodes.heartbeat_age_s"}
        assert not diff, (kind, diff)
    for (*_, x), (*_, y) in zip(a["control"], b["control"]):
        for dx, dy in zip(x.dofs, y.dofs):
            assert dx.reference_position == pytest.approx(dy.reference_position, abs=1e-9)
            assert dx.tau_demand == pytest.approx(dy.tau_demand, abs=1e-6)
    # inproc has no bus protocol: no SYNC and no vehicle heartbeat; every other frame is there
    assert {f.message_name for *_, f in b["can"]} - {f.message_name for *_, f in a["can"]} == {
        "SYNC",
        "HEARTBEAT_VEHICLE",
    }
    assert {f.message_name for *_, f in a["can"]} <= {f.message_name for *_, f in b["can"]}


@pytest.mark.hil
@needs_bus
def test_lockstep_run_with_an_unwritable_log_completes(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    path = str(tmp_path / "file" / "run.mcap")
    p = cli("run", SCEN, "--transport", "lockstep", "--bus", TRANSPORT, "--log", path, "--json")
    assert p.returncode == 1, p.stderr
    assert json.loads(p.stdout)["sim_s"] == 160.0
    assert any(x.startswith("error:") and path in x for x in p.stderr.splitlines()), p.stderr


def rig_bench_live(params: dict, tmp: Path) -> dict:
    """Inside the namespace: `bench --headless` with a subscriber of our own on its tether."""
    from drivers.link import keys
    from drivers.link.config import LinkConfig, open_session
    from drivers.link.loopback import free_port, unique_vehicle_id

    out = Path(params["out"])
    vid = unique_vehicle_id("live")
    tether = f"tcp/127.0.0.1:{free_port()}"
    session = open_session(LinkConfig("viewer", vid, connect=(tether,)))
    live: dict[str, list[str]] = {}
    subs = []
    for kind in ("control", "thrusters", "state", "mode", "truth"):

        def cb(sample, kind=kind) -> None:
            live.setdefault(kind, []).append(sample.payload.to_bytes().hex())

        subs.append(session.declare_subscriber(keys.key(vid, kind), cb))
    p = subprocess.run(
        snorkel()
        + [
            "bench",
            "--headless",
            "--transport",
            "lockstep",
            "--bus",
            TRANSPORT,
            "--scenario",
            SCEN,
            "--vehicle-id",
            vid,
            "--tether-listen",
            tether,
            "--log",
            str(out / "bench.mcap"),
            "--json",
            "--insecure",
        ],
        capture_output=True,
        text=True,
        env=ENV,
        cwd=ROOT,
        timeout=120,
    )
    time.sleep(0.3)
    for s in subs:
        s.undeclare()
    session.close()
    (out / "live.json").write_text(json.dumps(live))
    return {"rc": p.returncode, "stdout": p.stdout, "stderr": p.stderr[-3000:]}


@pytest.mark.hil
@needs_bus
def test_bench_headless_log_equals_the_live_telemetry(tmp_path: Path) -> None:
    r = rig(__file__, "bench_live", {"out": str(tmp_path)}, timeout=180)
    assert r["rc"] == 0, r["stderr"]
    result = json.loads(r["stdout"])
    log = tmp_path / "bench.mcap"
    assert result["log"] == str(log)
    d = check_run_log(log, result, f"lockstep-{TRANSPORT}")
    metrics_equal_run_json(log, result)
    live = json.loads((tmp_path / "live.json").read_text())
    for kind in ("control", "thrusters", "state", "mode"):
        logged = {data.hex() for _, _, data, _ in d["by_kind"][kind]}
        seen = live.get(kind, [])
        assert len(seen) >= N // 2, (kind, len(seen))  # the viewer joined early in the run
        missing = [x for x in seen if x not in logged]
        assert not missing, f"{kind}: {len(missing)} of {len(seen)} live samples are not in the log"
    assert "truth" not in live, "the truth reached a session connected through the vehicle's tether"


@pytest.mark.hil
@needs_bus
def test_kill_9_of_a_real_run_keeps_all_but_the_last_second(tmp_path: Path) -> None:
    """A realtime run (its recorder a process in the run's process group), killed with SIGKILL mid-run."""
    log = tmp_path / "run.mcap"
    p = subprocess.Popen(
        snorkel() + ["run", SCEN, "--transport", "realtime", "--bus", TRANSPORT, "--log", str(log)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env={**ENV, "TMPDIR": str(tmp_path)},  # the killed run's scratch folder goes with tmp_path
        cwd=ROOT,
        start_new_session=True,
    )
    from drivers import logread

    def recorded_control() -> int:
        try:
            rep = logread.check(log, decode=False)
        except Exception:  # noqa: BLE001 - not created yet
            return 0
        return sum(c.message_count for c in rep.channels if c.topic.endswith("/control"))

    deadline = time.monotonic() + 40
    while recorded_control() < 30 and time.monotonic() < deadline and p.poll() is None:
        time.sleep(0.25)
    time.sleep(1.5)  # the run is well under way (>= 4.5 s of control recorded)
    assert p.poll() is None, p.stderr.read() if p.stderr else ""
    t_kill = time.time_ns()
    os.killpg(p.pid, signal.SIGKILL)
    p.wait(10)
    chk = cli("log", "check", str(log), "--json")
    assert chk.returncode == 1, chk.stdout  # damaged: no footer
    rep = json.loads(chk.stdout)
    assert not rep["complete"]
    counts = {c["topic"].rsplit("/", 1)[-1]: c["message_count"] for c in rep["channels"]}
    assert counts.get("control", 0) >= 30 and counts.get("truth", 0) >= 30, counts
    assert t_kill - rep["last_good_log_time_ns"] < 1_000_000_000, (t_kill - rep["last_good_log_time_ns"]) / 1e9
    rec = cli("log", "recover", str(log), "-o", str(tmp_path / "fixed.mcap"))
    assert rec.returncode == 0, rec.stderr
    fixed = read_mcap(tmp_path / "fixed.mcap")
    assert {k: len(v) for k, v in fixed["by_kind"].items()} == {k: n for k, n in counts.items() if n}
    assert "run" in fixed["metadata"]
    ctl = [m.step for *_, m in fixed["by_kind"]["control"]]
    assert ctl == list(range(ctl[0], ctl[0] + len(ctl)))  # a gapless prefix of the run


RIGS = {"bench_live": rig_bench_live}

if __name__ == "__main__":
    rig_main(RIGS)
