"""A real world + vehicle run (realtime, udp bus, control period 0.02 s, telemetry 50 Hz) with a
station joined through an in-process tether; run inside `unshare --net` (tests/test_vehicle_link_full.py).

    link_session_full.py clean   TCP tether: late-joiner snapshot, 50 Hz no loss, InjectFault applied
                                 by the world, start_scenario, mid-scenario controller switch, cut ->
                                 failsafe, restore, arm refused, rearm, marker, stop_scenario
    link_session_full.py lossy   UDP locator, 100 ms latency and 5 % datagram loss once met

Prints one line `RESULT <json>` with the raw measurements; the test judges them.
"""

import atexit
import json
import shutil
import sys
import tempfile
import threading
import time
import tomllib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: link_rig

import numpy as np  # noqa: E402
from link_rig import wait_for  # noqa: E402

from drivers.link.commands import CommandClient  # noqa: E402
from drivers.link.config import LinkConfig, open_session  # noqa: E402
from drivers.link.impairment import Impairment  # noqa: E402
from drivers.link.loopback import free_port, unique_vehicle_id  # noqa: E402
from drivers.link.presence import PresenceWatcher, declare_presence  # noqa: E402
from drivers.link.telemetry import TelemetrySubscriber  # noqa: E402
from drivers.link.tether import Tether  # noqa: E402
from drivers.proto import VehicleSnapshot  # noqa: E402
from drivers.proto import command_pb2 as C  # noqa: E402
from hil.config import CONFIG_DIR  # noqa: E402
from hil.runner import Bench  # noqa: E402
from hil.transport.bus_run import run_over_bus  # noqa: E402

MODE = sys.argv[1] if len(sys.argv) > 1 else "clean"
PERIOD = 0.02
DURATION = 26.0
proto = "udp" if MODE == "lossy" else "tcp"

import socket  # noqa: E402

vid = unique_vehicle_id("full")
veh_ep = f"{proto}/127.0.0.1:{free_port(socket.SOCK_DGRAM if proto == 'udp' else socket.SOCK_STREAM)}"
# the world's bench-side fault session reaches the vehicle on its own tcp endpoint (not via the tether)
fault_ep = f"tcp/127.0.0.1:{free_port()}"
tmp = Path(tempfile.mkdtemp(prefix="snorkel-full-"))
atexit.register(shutil.rmtree, tmp, True)  # the scenario file goes with the script, whatever its end
text = (
    (CONFIG_DIR / "scenarios" / "sine-yaw-demo.toml")
    .read_text()
    .replace("duration_s = 60.0", f"duration_s = {DURATION}")
)
scen = tmp / "full-run.toml"
scen.write_text(text.replace('name = "sine-yaw-demo"', 'name = "full-run"'))
bench = Bench.load(str(scen), "yaw=pi")
bench.ctrl = type(bench.ctrl).model_validate({**bench.ctrl.model_dump(by_alias=True), "control_period_s": PERIOD})
n_steps = bench.n_steps

tether = Tether(f"{proto}/127.0.0.1:0", veh_ep, seed=3).start()
res: dict = {}


def go():
    try:
        res["r"] = run_over_bus(
            bench,
            "realtime",
            "udp",
            extra_world=["--control-period", str(PERIOD), "--vehicle-id", vid, "--fault-connect", fault_ep],
            extra_vehicle=[
                "--control-period",
                str(PERIOD),
                "--vehicle-id",
                vid,
                "--link-listen",
                f"{veh_ep},{fault_ep}",
                "--station",
                "--telemetry-hz",
                "50",
                "--failsafe-s",
                "1.0",
            ],
        )
    except BaseException as err:  # noqa: BLE001
        res["error"] = repr(err)


t0 = time.monotonic()
th = threading.Thread(target=go)
th.start()
out: dict = {"mode": MODE, "n_steps": n_steps, "period": PERIOD}
s = open_session(LinkConfig("station", vid, connect=(tether.endpoint,)))
vehicle_seen = PresenceWatcher(s, vid, "vehicle")
assert vehicle_seen.wait(True, 20), "vehicle never appeared"
out["vehicle_seen_s"] = time.monotonic() - t0
tok = declare_presence(s, vid, "station")
lock = threading.Lock()
ctl, modes, bus, events = [], [], [], []


def on_ctl(m):
    y = next(d for d in m.dofs if d.dof == "yaw")
    with lock:
        ctl.append((time.time_ns(), m.step, m.stamp_ns, y.controller, y.tau_demand, y.reference_velocity))


subs = [
    TelemetrySubscriber(s, vid, "control", on_ctl),
    TelemetrySubscriber(s, vid, "mode", lambda m: modes.append((time.time_ns(), m.mode, m.reason, m.scenario))),
    TelemetrySubscriber(
        s,
        vid,
        "bus",
        lambda m: bus.append((m.frames_rx, m.frames_tx, m.bus_load_percent, m.transport, dict(m.bad_frames_by_kind))),
    ),
    TelemetrySubscriber(s, vid, "events", lambda m: events.append(m.text)),
]
cli = CommandClient(s, vid)
assert wait_for(lambda: len(ctl) > 10, 15), "no control telemetry"
out["step_at_join"] = ctl[0][1]
out["first_control_s"] = time.monotonic() - t0


def send(timeout=3.0, retries=1, **kw):
    cmd = C.Command(**kw)
    last = None
    for _ in range(retries):
        try:
            r = cli.send(cmd, timeout)  # same id on every retry: idempotent
            return [r.applied, r.reason]
        except Exception as err:  # noqa: BLE001
            last = str(err)
    return [False, f"no reply: {last}"]


# late joiner: one query, everything at once
replies = list(s.get(f"snorkel/{vid}/config", timeout=3))
snap = VehicleSnapshot.FromString(replies[0].ok.payload.to_bytes())
cfg = tomllib.loads(snap.config_toml)
out["snapshot"] = {
    "mode": snap.mode.mode,
    "scenario": cfg["scenario"]["name"],
    "period": cfg["controllers_config"]["control_period_s"],
    "yaw": cfg["live"]["yaw"]["controller"],
    "yaw_gains": cfg["live"]["yaw"]["gains"],
    "control_step": snap.control.step,
    "n_dofs": len(snap.control.dofs),
    "n_thrusters": len(snap.thrusters.thrusters),
    "n_nodes": len(snap.nodes.nodes),
    "state_stamp": snap.state.stamp_ns,
    "bus_transport": snap.bus.transport,
    "bus_rx": snap.bus.frames_rx,
}
out["arm"] = send(arm=C.Arm())
t_arm = time.time_ns()

if MODE == "clean":
    time.sleep(0.5)
    out["fault"] = send(inject_fault=C.InjectFault(node="gyro", kind="bias", value=0.01, duration_s=1.0))
    out["fault_bad"] = send(inject_fault=C.InjectFault(node="gyro", kind="prop_dead"))
    out["start"] = send(start_scenario=C.StartScenario(name="paper-5.1-square"))
    time.sleep(3.0)
    out["switch"] = send(select_controller=C.SelectController(dof="yaw", controller="afsm"))
    time.sleep(2.0)
    with lock:
        last = ctl[-1]
    cut_ns = time.time_ns()
    tether.cut()
    out["cut_wall"] = cut_ns / 1e9
    time.sleep(2.5)
    with lock:
        out["window"] = [c[1] for c in ctl if t_arm <= c[0] <= cut_ns]
    tether.restore()
    out["rejoined"] = wait_for(lambda: time.time_ns() - ctl[-1][0] < 100e6 and ctl[-1][0] > cut_ns, 6)
    time.sleep(0.5)
    out["mode_after_restore"] = modes[-1][1:3]
    out["arm_after_restore"] = send(arm=C.Arm())
    out["rearm"] = send(rearm=C.Rearm())
    time.sleep(0.5)
    out["mode_after_rearm"] = modes[-1][1]
    out["marker"] = send(marker=C.Marker(text="full-run marker"))
    out["stop"] = send(stop_scenario=C.StopScenario())
    time.sleep(0.5)
    out["mode_after_stop"] = modes[-1][1:]
    # the cut instant in vehicle steps, from the last sample received before it
    out["k_cut"] = last[1] + (cut_ns - last[2]) / (PERIOD * 1e9)
    with lock:
        out["switch_step"] = next(c[1] for c in ctl if c[3] == "afsm")
else:
    time.sleep(1.0)
    tether.set_impairment(Impairment(latency_ms=100.0, loss=0.05))
    t_imp = time.time_ns()
    time.sleep(4.0)
    with lock:
        out["step_at_cmd"] = ctl[-1][1]
    out["cmd_under_loss"] = send(
        timeout=1.5, retries=6, set_reference=C.SetReference(dof="yaw", shape="sine", amplitude=0.1, frequency_hz=0.1)
    )
    time.sleep(1.0)
    t_end = time.time_ns()
    with lock:
        win = [c for c in ctl if t_imp + 0.5e9 <= c[0] <= t_end]
    out["lossy_steps"] = [c[1] for c in win]
    out["lossy_latency_ms"] = [(c[0] - c[2]) / 1e6 for c in win]
    out["lossy_tau"] = {int(c[1]): c[4] for c in win}
    out["modes_after_arm"] = sorted({m[1] for m in modes if m[0] > t_arm + 0.3e9})
    out["tether"] = {k: v for k, v in vars(tether.stats).items() if isinstance(v, (int, float))}

for x in subs:
    x.close()
tok.undeclare()
vehicle_seen.close()
s.close()
th.join()
tether.stop()
if "error" in res:
    print("RESULT " + json.dumps({"error": res["error"]}))
    sys.exit(1)
record, info = res["r"]
c = record.control_cols
out["record_steps"] = len(c["t"])
out["record_t_ok"] = bool(np.allclose(np.diff(np.asarray(c["t"])), PERIOD))
out["setpoint_port"] = list(map(float, c["setpoint0"]))
out["setpoint_stbd"] = list(map(float, c["setpoint1"]))
out["yaw_tau"] = list(map(float, c["yaw.tau"]))
out["bus"] = bus[-1] if bus else None
out["events"] = events
out["transport"] = info["transport"]
out["vehicle_events"] = info["stats"]["vehicle"].get("events", [])
out["link_events"] = info["stats"]["vehicle"].get("link_events", [])
out["world_faults"] = info["stats"]["world"].get("operator_faults")
print("RESULT " + json.dumps(out))
