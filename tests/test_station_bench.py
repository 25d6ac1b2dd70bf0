"""The operator station (Textual Pilot) against a real bench: `snorkel-hil world`, `vehicle` and `tether`
processes on the udp bus in a private network namespace (tests/scripts/station_bench_session.py does the
session and reports JSON).  What the vehicle published decides every check."""
from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
SETUP = "ip link set lo up && ip route add 224.0.0.0/4 dev lo && exec env SNORKEL_NETNS=1 \"$@\""

pytestmark = pytest.mark.timeout(240)


def run_session() -> dict:
    r = subprocess.run(["unshare", "--net", "--", "sh", "-c", SETUP, "x", sys.executable,
                        str(HERE / "scripts" / "station_bench_session.py")],
                       capture_output=True, text=True, timeout=200)
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
    assert line, r.stdout[-2000:] + r.stderr[-3000:]
    return json.loads(line[0][7:])


@pytest.mark.skipif(shutil.which("unshare") is None, reason="needs unshare (util-linux) for a private namespace")
def test_station_against_world_vehicle_tether_processes() -> None:
    out = run_session()
    print(json.dumps({k: out.get(k) for k in ("steps", "banner_after_s", "link_back_after_s", "rtt_ms_final")}))
    assert out["ok"], out.get("error", "") + "\n" + out.get("traceback", "") + "\n" + "\n".join(out.get("events_tail", []))
    assert out["transport"] == "realtime-udp"
    assert out["mode_at_start"] == "disarmed"
    assert out["yaw_subtitle"] == "AFSM"
    # the preset's 10 deg/s square, as the vehicle's reference model delivers it
    assert abs(abs(out["yaw_ref_v_after"]) - math.radians(10)) < math.radians(0.5)
    assert any(abs(x) > 1e-3 for x in out["tau_applied_before_estop"])
    assert any(abs(x) > 1e-3 for x in out["thrust_before_estop"])
    # e-stop: the real vehicle disarms; the screen says so (its state, not the operator's wish)
    assert out["mode_after_estop"] == ["disarmed", "emergency stop"]
    assert "DISARMED" in out["mode_panel_after_estop"]
    assert out["thrust_after_estop"] == [0.0] * 4 and out["tau_applied_after_estop"] == [0.0] * 3
    assert out["cut"]["cut"] is True and out["restore"]["cut"] is False
    assert out["banner_after_s"] < 1.0
    assert "LINK LOST" in out["banner_text"]
    assert out["mode_after_restore"][0] == "failsafe"
    assert "REJECTED" in out["arm_in_failsafe"] and out["mode_after_rejected_arm"] == "failsafe"
    assert out["mode_after_rearm_no"] == "failsafe"
    assert out["mode_final"] == ["armed", "operator re-arm"]
    assert out["rtt_ms_final"] == out["rtt_ms_final"]   # an RTT was measured (not NaN)
    assert out["run_error"] is None
    assert all(p["exit_code"] is not None for p in out["processes"])
