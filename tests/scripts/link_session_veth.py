"""netns + veth mode: world + vehicle + tether in this (private) namespace, the station in its own,
joined by a veth pair with the tether in the path (hil/link_netns.py). Run inside `unshare --net`."""

import atexit
import json
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from drivers.link.loopback import free_port, unique_vehicle_id  # noqa: E402
from drivers.link.tether import Tether  # noqa: E402
from hil.config import CONFIG_DIR  # noqa: E402
from hil.link_netns import StationNetns  # noqa: E402
from hil.runner import Bench  # noqa: E402
from hil.transport.bus_run import run_over_bus  # noqa: E402

HERE = Path(__file__).resolve().parent
vid = unique_vehicle_id("veth")
veh_ep = f"tcp/127.0.0.1:{free_port()}"
tmp = Path(tempfile.mkdtemp(prefix="snorkel-veth-"))
atexit.register(shutil.rmtree, tmp, True)  # the scenario file goes with the script, whatever its end
scen = tmp / "veth-run.toml"
scen.write_text(
    (CONFIG_DIR / "scenarios" / "sine-yaw-demo.toml")
    .read_text()
    .replace("duration_s = 60.0", "duration_s = 24.0")
    .replace('name = "sine-yaw-demo"', 'name = "veth-run"')
)
bench = Bench.load(str(scen), "yaw=pi")
out = {}
res = {}


def go():
    try:
        # --allow-lan: once the veth exists this namespace no longer looks private (drivers/netns.py
        # wants lo only); the bus's multicast still routes to lo, the veth leads only to the station
        res["r"] = run_over_bus(
            bench,
            "realtime",
            "udp",
            extra_world=["--allow-lan"],
            extra_vehicle=["--allow-lan", "--vehicle-id", vid, "--link-listen", veh_ep, "--station"],
        )
    except BaseException as err:  # noqa: BLE001
        res["error"] = repr(err)


th = threading.Thread(target=go)
th.start()
time.sleep(1.5)  # run_over_bus checked the namespace and started the processes
with StationNetns() as ns:
    tether = Tether(f"tcp/{ns.veth_v}:0", veh_ep, allow_lan=True).start()  # the veth address: LAN by design
    tether_ep = tether.endpoint
    st = subprocess.Popen(
        ns.command([sys.executable, str(HERE / "link_station_veth.py"), vid, tether_ep, veh_ep]),
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    for line in st.stdout:
        if line.startswith("PHASE cut"):
            time.sleep(0.2)
            tether.cut()
            time.sleep(2.5)
            tether.restore()
            st.stdin.write("go\n")
            st.stdin.flush()
        elif line.startswith("RESULT "):
            out["station"] = json.loads(line[7:])
    st.wait(30)
    th.join(120)
    tether.stop()
    out["error"] = res.get("error")
    if "r" in res:
        out["transport"] = res["r"][1]["transport"]
print("RESULT " + json.dumps(out))
