"""A station session against the real vehicle over the link (world and vehicle processes on the
udp bus): arm, select a controller, a bad controller, a preset, a retried command, the station
leaving (failsafe) and arming in failsafe.  Prints one line ``RESULT {json}``."""

import json
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from drivers.link.commands import CommandClient  # noqa: E402 - after the repo root is on sys.path
from drivers.link.config import LinkConfig, open_session  # noqa: E402
from drivers.link.loopback import free_port, unique_vehicle_id  # noqa: E402
from drivers.link.presence import declare_presence  # noqa: E402
from drivers.link.telemetry import TelemetrySubscriber  # noqa: E402
from drivers.proto import command_pb2 as C  # noqa: E402
from hil.config import CONFIG_DIR  # noqa: E402
from hil.runner import Bench  # noqa: E402
from hil.transport.bus_run import run_over_bus  # noqa: E402

vid = unique_vehicle_id()
ep = f"tcp/127.0.0.1:{free_port()}"
# the demo scenario cut to 25 s: long enough for every step below (~12 s), short enough for CI
_sc = Path(tempfile.mkdtemp()) / "link-demo-25s.toml"
_sc.write_text(
    (CONFIG_DIR / "scenarios" / "sine-yaw-demo.toml")
    .read_text()
    .replace("duration_s = 60.0", "duration_s = 25.0")
    .replace('name = "sine-yaw-demo"', 'name = "link-demo-25s"')
)
b = Bench.load(str(_sc), "yaw=pi")
res = {}


def go():
    res["r"] = run_over_bus(b, "realtime", "udp", extra_vehicle=["--vehicle-id", vid, "--link-listen", ep, "--station"])


def reply(command) -> list:
    r = cli.send(command, 3)
    return [r.applied, r.reason]


th = threading.Thread(target=go)
th.start()
time.sleep(3)
s = open_session(LinkConfig("station", vid, connect=(ep,)))
tok = declare_presence(s, vid, "station")
got = []
sub = TelemetrySubscriber(s, vid, "mode", lambda m: got.append(m.mode))
ctl = []
sub2 = TelemetrySubscriber(
    s, vid, "control", lambda m: ctl.append({d.dof: (d.controller, d.reference_velocity) for d in m.dofs})
)
cli = CommandClient(s, vid)
# the vehicle's first mode sample (its start-up under load can take longer than the 3 s above)
deadline = time.monotonic() + 20.0
while not got and time.monotonic() < deadline:
    time.sleep(0.05)
out = {"mode_before_arm": got[-1] if got else None}
out["arm"] = reply(C.Command(arm=C.Arm()))
out["select"] = reply(C.Command(select_controller=C.SelectController(dof="yaw", controller="afsm")))
out["bogus"] = reply(C.Command(select_controller=C.SelectController(dof="yaw", controller="bogus")))
out["preset"] = reply(C.Command(set_reference=C.SetReference(preset="yaw-rate-square")))
cmd = C.Command(id="fixed-id-1", arm=C.Arm())
r1 = cli.send(cmd, 3)
r2 = cli.send(cmd, 3)
out["retry_duplicate"] = r2.duplicate
time.sleep(2)
out["mode_armed"] = got[-1]
out["yaw_controller"] = ctl[-1]["yaw"][0]
out["yaw_ref_v"] = ctl[-1]["yaw"][1]
tok.undeclare()
time.sleep(2.0)
out["mode_after_station_left"] = got[-1]
out["arm_in_failsafe"] = reply(C.Command(arm=C.Arm()))
s.close()
th.join()
out["transport"] = res["r"][1]["transport"]
print("RESULT " + json.dumps(out))
