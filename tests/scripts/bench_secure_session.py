"""`snorkel-hil bench`'s secured link (TLS + usrpwd + the vehicle's default-deny ACL) against the real
world, vehicle and tether processes (hil.bench_run.RecordedBusRun, as `bench --headless` builds it), on
the udp bus: run inside `unshare --net` (tests/test_bench_secure.py); prints one `RESULT {json}` line.

While the run goes on, through the tether: a viewer (viewer credentials) reads telemetry and its
command times out; the station user's marker and operator fault (vehicle -> world relay, world user)
are applied; a plain-TCP session meets nothing.  The log must hold the telemetry and the truth.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # netns_session

from netns_session import during_run  # noqa: E402

from drivers import proto  # noqa: E402
from drivers.link.commands import CommandClient  # noqa: E402
from drivers.link.config import LinkConfig, open_session  # noqa: E402
from drivers.link.presence import PresenceWatcher  # noqa: E402
from drivers.link.security import ensure_bench_secrets  # noqa: E402
from drivers.link.telemetry import TelemetrySubscriber  # noqa: E402
from hil.bench_run import RecordedBusRun  # noqa: E402
from hil.errors import LinkError  # noqa: E402
from hil.runner import Bench  # noqa: E402

SCENARIO = sys.argv[1] if len(sys.argv) > 1 else "fault-thruster"
out: dict = {"scenario": SCENARIO}


def checks(rb: RecordedBusRun, secrets) -> None:
    vid, ep = rb.vid, rb.tether_ep
    station = open_session(LinkConfig("station", vid, connect=(ep,), security=secrets.for_role("station")))
    viewer = open_session(LinkConfig("viewer", vid, connect=(ep,), security=secrets.for_role("viewer")))
    plain = open_session(LinkConfig("station", vid, connect=("tcp/" + ep.split("/", 1)[1],)))
    try:
        events: list[str] = []
        TelemetrySubscriber(station, vid, "events", lambda m: events.append(m.text))
        seen = {"viewer": 0, "plain": 0}
        subs = [
            TelemetrySubscriber(viewer, vid, "state", lambda m: seen.__setitem__("viewer", seen["viewer"] + 1)),
            TelemetrySubscriber(plain, vid, "state", lambda m: seen.__setitem__("plain", seen["plain"] + 1)),
        ]
        out["station_sees_vehicle"] = PresenceWatcher(station, vid, "vehicle").wait(True, 10.0)
        deadline = time.monotonic() + 5.0
        while seen["viewer"] == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        out["viewer_state_samples"] = seen["viewer"]
        t = time.monotonic()
        try:
            reply = CommandClient(viewer, vid).send(
                proto.Command(marker=proto.Marker(text="viewer-was-here")), timeout_s=2.0
            )
            out["viewer_command"] = f"REPLY applied={reply.applied} {reply.reason}"
        except LinkError as err:
            out["viewer_command"] = f"LinkError: {err}"
        out["viewer_command_s"] = time.monotonic() - t
        client = CommandClient(station, vid)
        r = client.send(proto.Command(marker=proto.Marker(text="station-was-here")), timeout_s=5.0)
        out["station_marker"] = [r.applied, r.reason]
        r = client.send(
            proto.Command(inject_fault=proto.InjectFault(node="gyro", kind="bias", value=0.01, duration_s=0.5)),
            timeout_s=5.0,
        )
        out["station_fault"] = [r.applied, r.reason]
        time.sleep(0.5)
        out["plain_sees_vehicle"] = PresenceWatcher(plain, vid, "vehicle").wait(True, 0.5)
        out["plain_state_samples"] = seen["plain"]
        out["events"] = [e for e in events if "MARKER" in e or "inject_fault" in e or "viewer" in e]
        del subs
    finally:
        for s in (station, viewer, plain):
            s.close()


def main() -> None:
    secrets = ensure_bench_secrets(Path(tempfile.mkdtemp()) / "secrets")
    bench = Bench.load(SCENARIO, None, None, None)
    log = Path(tempfile.mkdtemp()) / "bench.mcap"
    rb = RecordedBusRun(bench, "realtime", "udp", log, secrets=secrets, telemetry_hz=10.0)
    out["tether_ep"] = rb.tether_ep

    record, info = rb.run(during_run(lambda: checks(rb, secrets), out, "check_error"))
    out["recorded"] = dict(rb.counts)
    out["steps"] = len(record.control_cols.get("t", [])) if record is not None else 0
    out["processes"] = [{"name": p.get("name"), "exit_code": p.get("exit_code")} for p in info["processes"]]


if __name__ == "__main__":
    try:
        main()
        out["ok"] = "check_error" not in out
    except Exception as err:  # noqa: BLE001
        out["ok"] = False
        out["error"] = f"{type(err).__name__}: {err}"
        out["traceback"] = traceback.format_exc()
    print("RESULT " + json.dumps(out), flush=True)
