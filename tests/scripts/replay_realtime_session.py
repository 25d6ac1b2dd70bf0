"""A recorded real-time bench run for replay (issue 12): world, vehicle, tether and recorder
processes (hil.bench_run.RecordedBusRun, as `bench` builds it, with a station) on the udp bus, run
inside `unshare --net` (tests/test_replay_realtime.py); prints one `RESULT {json}` line.

The run: a dead port thruster (4-6 s), a silent gyro (9-10.5 s: stale, then lost) and pressure
frames failing on the wire (12-13.5 s: CAN error frames, EMCY) from the scenario; a station joins
through the tether, arms, switches the yaw controller, then the tether is cut (control socket) for
2.5 s, long enough for failsafe (1 s), restored, and the operator re-arms; then the world process
is stopped (SIGSTOP) for 0.4 s (the vehicle steps on its timer, late SYNCs follow) and the vehicle
process for 0.8 s (a stall: stale frames dropped, a resync).  Then `snorkel-hil replay` of the log
(in this process).  Mid-run, 20 bad frames are sent onto the bus.  The log stays for the test (``log`` in RESULT).
"""

from __future__ import annotations

import json
import os
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # netns_session

from netns_session import during_run  # noqa: E402

from drivers.link.commands import CommandClient  # noqa: E402
from drivers.link.config import LinkConfig, open_session  # noqa: E402
from drivers.link.loopback import free_port  # noqa: E402
from drivers.link.presence import PresenceWatcher, declare_presence  # noqa: E402
from drivers.link.telemetry import TelemetrySubscriber  # noqa: E402
from drivers.link.tether_control import control  # noqa: E402
from drivers.proto import command_pb2 as C  # noqa: E402
from hil.bench_run import RecordedBusRun  # noqa: E402
from hil.config import CONFIG_DIR  # noqa: E402
from hil.replay.engine import replay_one  # noqa: E402
from hil.runner import Bench  # noqa: E402

out: dict = {}
FAULTS = """
[[faults]]
at_s = 4.0
node = "thruster_port"
kind = "prop_dead"
duration_s = 2.0

[[faults]]
at_s = 9.0
node = "gyro"
kind = "silence"
duration_s = 1.5

[[faults]]
at_s = 12.0
node = "pressure"
kind = "corrupt"
value = 0.5
duration_s = 1.5
"""


#: The run's length (s). On an idle machine the vehicle's stop comes ~8 s after it appears (timeline_s),
#: later on a loaded one (presence, replies, mode changes take longer): fault-thruster's own 16 s left
#: too little room for the stop's stall and resync to fall inside the run.
DURATION_S = 22.0


def scenario_file(folder: Path) -> Path:
    text = (CONFIG_DIR / "scenarios" / "fault-thruster.toml").read_text()
    head = text[: text.index("[[faults]]")]
    assert head.count("duration_s = 16.0") == 1, "fault-thruster.toml's duration line changed"
    text = head.replace("duration_s = 16.0", f"duration_s = {DURATION_S}") + FAULTS
    p = folder / "replay-rt.toml"
    p.write_text(text.replace('name = "fault-thruster"', 'name = "replay-rt"'))
    return p


def pause(procs: list, side: str, seconds: float) -> None:
    """SIGSTOP the bench's `side` process (world | vehicle) for ``seconds``."""
    p = next(p for p in procs if side in p.args)
    os.kill(p.pid, signal.SIGSTOP)
    time.sleep(seconds)
    os.kill(p.pid, signal.SIGCONT)


BAD_FRAMES = 20  # sent onto the bus mid-run: 10 of an id the DBC does not know, 10 of a wrong length


def send_bad_frames(procs: list) -> None:
    """Frames the vehicle must count as bad (unknown id, wrong DLC), onto the run's udp bus."""
    import can

    from drivers.bus import open_bus
    from drivers.can_codec import CanCodec

    args = next(p for p in procs if "vehicle" in p.args).args
    bus = open_bus("udp", port=int(args[args.index("--port") + 1]))
    codec = CanCodec()
    known = {codec.frame_id(m) for m in codec.message_names()}
    unknown = next(i for i in range(0x7FF, 0, -1) if i not in known)
    gyro = codec.frame_id("GYRO_RATES")
    try:
        for i in range(BAD_FRAMES // 2):
            bus.send(can.Message(arbitration_id=unknown, data=bytes([i]), is_extended_id=False))
            bus.send(can.Message(arbitration_id=gyro, data=bytes(codec.length("GYRO_RATES") - 1), is_extended_id=False))
            time.sleep(0.01)
    finally:
        bus.shutdown()


def operator_session(rb: RecordedBusRun, tether_control: int) -> None:
    vid = rb.vid
    s = open_session(LinkConfig("station", vid, connect=(rb.tether_ep,)))
    try:
        modes: list[str] = []
        sub = TelemetrySubscriber(s, vid, "mode", lambda m: modes.append(m.mode))
        assert PresenceWatcher(s, vid, "vehicle").wait(True, 20), "vehicle never appeared"
        t_up = time.monotonic()
        timeline = out["timeline_s"] = {}  # s after the vehicle appeared, for a failure's message

        def mark(what: str) -> None:
            timeline[what] = round(time.monotonic() - t_up, 2)

        tok = declare_presence(s, vid, "station")
        cli = CommandClient(s, vid)

        def send(**kw) -> list:
            try:
                r = cli.send(C.Command(**kw), 3.0)
                return [r.applied, r.reason]
            except Exception as err:  # noqa: BLE001 - reported in RESULT
                return [False, f"no reply: {err}"]

        deadline = time.monotonic() + 10
        while not modes and time.monotonic() < deadline:
            time.sleep(0.05)
        mark("arm")
        out["arm"] = send(arm=C.Arm())
        time.sleep(1.0)
        out["switch"] = send(select_controller=C.SelectController(dof="yaw", controller="afsm"))
        time.sleep(1.0)
        mark("cut")
        out["cut"] = control("127.0.0.1", tether_control, "cut")
        time.sleep(2.5)
        out["restore"] = control("127.0.0.1", tether_control, "restore")
        deadline = time.monotonic() + 6
        seen = len(modes)
        while len(modes) <= seen + 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        out["mode_after_restore"] = modes[-1] if modes else None
        mark("rearm")
        out["rearm"] = send(rearm=C.Rearm())
        send_bad_frames(rb.procs)
        out["bad_frames_sent"] = BAD_FRAMES
        time.sleep(1.0)
        mark("world paused")
        pause(rb.procs, "world", 0.4)
        time.sleep(1.0)
        mark("vehicle paused")
        pause(rb.procs, "vehicle", 0.8)
        mark("vehicle resumed")
        del sub, tok
    finally:
        s.close()


def main() -> None:
    folder = Path(tempfile.mkdtemp(prefix="snorkel-replay-rt-"))
    bench = Bench.load(str(scenario_file(folder)), "yaw=pi")
    log = folder / "rt.mcap"
    port = free_port()
    rb = RecordedBusRun(bench, "realtime", "udp", log, headless=False, extra_tether=["--control", str(port)])
    out["log"] = str(log)

    record, _info = rb.run(during_run(lambda: operator_session(rb, port), out, "session_error"))
    out["log_ok"] = rb.log_ok
    out["steps"] = len(record.control_cols.get("t", [])) if record is not None else 0
    t = time.perf_counter()
    res = replay_one(log)
    out["replay_s"] = time.perf_counter() - t
    out["replay"] = res.to_json()
    out["recorded_modes"] = sorted(set(res_modes(log)))


def res_modes(log: Path) -> list[str]:
    from hil.replay.source import read_log

    return read_log(log).modes


if __name__ == "__main__":
    try:
        main()
    except Exception as err:  # noqa: BLE001
        out["error"] = f"{type(err).__name__}: {err}"
        out["traceback"] = traceback.format_exc()
    print("RESULT " + json.dumps(out), flush=True)
