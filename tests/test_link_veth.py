"""netns + veth mode (hil/link_netns.py): world, vehicle and tether in one private namespace, the
station in another, joined only by a veth pair through the tether: the station cannot reach the
vehicle's endpoint directly, telemetry and commands pass through the tether, a cut -> failsafe kept
after the restore until `rearm` (tests/scripts/link_session_veth.py)."""

import os
import shutil
from pathlib import Path

import pytest
from netns_session import run_session

HERE = Path(__file__).resolve().parent


@pytest.mark.skipif(
    shutil.which("unshare") is None or shutil.which("nsenter") is None or os.geteuid() != 0,
    reason="needs root, unshare and nsenter for network namespaces and a veth pair",
)
def test_station_in_its_own_namespace_through_veth_and_tether():
    out = run_session(HERE / "scripts" / "link_session_veth.py", timeout_s=180)
    assert out["error"] is None and out["transport"] == "realtime-udp", out
    st = out["station"]
    assert st["direct_reaches_vehicle"] is False  # only the tether leads to the vehicle
    assert st["vehicle_seen"] and st["arm"][0]
    first, last, n = st["steps"]
    assert n == last - first + 1 and n >= 25  # 10 Hz, nothing lost through veth + tether
    assert st["rejoined"] and st["mode_after_restore"] == "failsafe"
    assert st["rearm"][0] and st["mode_after_rearm"] == "armed"
