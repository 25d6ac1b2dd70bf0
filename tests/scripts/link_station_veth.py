"""The station's half of tests/scripts/link_session_veth.py, run inside the station's namespace."""

import json
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: link_rig
from link_rig import wait_for  # noqa: E402

from drivers.link.commands import CommandClient  # noqa: E402
from drivers.link.config import LinkConfig, open_session  # noqa: E402
from drivers.link.presence import PresenceWatcher, declare_presence  # noqa: E402
from drivers.link.telemetry import TelemetrySubscriber  # noqa: E402
from drivers.proto import command_pb2 as C  # noqa: E402

vid, ep, direct = sys.argv[1:4]
out = {}
# the vehicle's own endpoint, from here: not reachable (it is the other namespace's loopback)
d = open_session(LinkConfig("viewer", vid, connect=(direct,)))
w = PresenceWatcher(d, vid, "vehicle")
out["direct_reaches_vehicle"] = w.wait(True, 2.0)
w.close()
d.close()
s = open_session(LinkConfig("station", vid, connect=(ep,)))
seen = PresenceWatcher(s, vid, "vehicle")
out["vehicle_seen"] = seen.wait(True, 20)
tok = declare_presence(s, vid, "station")
lock = threading.Lock()
ctl, modes = [], []
subs = [
    TelemetrySubscriber(s, vid, "control", lambda m: ctl.append((time.monotonic(), m.step))),
    TelemetrySubscriber(s, vid, "mode", lambda m: modes.append(m.mode)),
]
cli = CommandClient(s, vid)
wait_for(lambda: len(ctl) > 3, 10)
r = cli.send(C.Command(arm=C.Arm()), 3)
out["arm"] = [r.applied, r.reason]
t0 = time.monotonic()
time.sleep(3.0)
steps = [k for t, k in ctl if t >= t0]
out["steps"] = [steps[0], steps[-1], len(steps)] if steps else []
print("PHASE cut", flush=True)
sys.stdin.readline()
t_restore = time.monotonic()
out["rejoined"] = wait_for(lambda: ctl[-1][0] > t_restore + 0.2, 8)
time.sleep(0.3)
out["mode_after_restore"] = modes[-1]
r = cli.send(C.Command(rearm=C.Rearm()), 3)
out["rearm"] = [r.applied, r.reason]
time.sleep(0.3)
out["mode_after_rearm"] = modes[-1]
for x in subs:
    x.close()
tok.undeclare()
seen.close()
s.close()
print("RESULT " + json.dumps(out), flush=True)
