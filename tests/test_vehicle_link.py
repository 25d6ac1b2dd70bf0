"""The vehicle process over the Zenoh link: commands applied or rejected with a reason, idempotent
retries, failsafe when the station goes away and no plain arm out of it (real world+vehicle
processes on the udp bus in a private namespace, realtime clock)."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from netns_session import run_session

HERE = Path(__file__).resolve().parent


def test_vehicle_never_imports_the_plant():
    code = (
        "import sys; import hil.transport.vehicle_loop, hil.vehicle_link, hil.vehicle, hil.autopilot; "
        "bad=[m for m in ('hil.plant','hil.world','hil.sensors') if m in sys.modules]; print(bad); "
        "sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.mark.skipif(shutil.which("unshare") is None, reason="needs unshare (util-linux) for a private namespace")
def test_operator_commands_and_failsafe_over_the_link():
    out = run_session(HERE / "scripts" / "link_session.py", timeout_s=180)
    print("transport:", out["transport"])
    assert out["transport"] == "realtime-udp"
    assert out["mode_before_arm"] == "disarmed"  # a station takes part: start disarmed
    assert out["arm"][0] and out["select"][0] and out["preset"][0]
    assert out["bogus"] == [False, "unknown controller 'bogus' (expected pi, sm, afsm, afsm-aw)"]
    assert out["retry_duplicate"] is True
    assert out["mode_armed"] == "armed" and out["yaw_controller"] == "afsm"
    assert abs(out["yaw_ref_v"]) > 0.01  # the preset's 10 deg/s square is running
    assert out["mode_after_station_left"] == "failsafe"
    assert out["arm_in_failsafe"][0] is False and "rearm" in out["arm_in_failsafe"][1]
