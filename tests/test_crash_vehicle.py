"""Vehicle and world kills on a real real-time bench (issue 14; tests/scripts/vehicle_kill_session.py
runs it in a private network namespace): world, vehicle and tether processes on the udp bus, the
operator station (StationApp) through the tether, a raw listener on the bus.  What the processes put
on the bus and the link decides every check."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from netns_session import run_session

HERE = Path(__file__).resolve().parent
pytestmark = [
    pytest.mark.timeout(200),
    pytest.mark.skipif(shutil.which("unshare") is None, reason="needs unshare (util-linux) for a private namespace"),
]

STATUS_PERIOD_S = 0.1  # THR_STATUS_* cycle time (configs/can DBC): the watchdog's zero shows in the next one
SLACK_S = 0.1  # real-time scheduling on a shared 2-core machine


@pytest.fixture(scope="module")
def kills() -> dict:
    out = run_session(HERE / "scripts" / "vehicle_kill_session.py", timeout_s=180)
    print(json.dumps({k: v for k, v in out.items() if k not in ("events_tail", "traceback")}, default=str))
    assert out["ok"], out.get("error", "") + "\n" + out.get("traceback", "") + "\n".join(out.get("events_tail", []))
    return out


def test_a_killed_vehicle_has_every_thruster_zeroed_by_the_worlds_watchdog_on_the_bus(kills) -> None:
    timeout = kills["setpoint_timeout_s"]
    zeroed = kills["watchdog_zero_after_last_setpoint_s"]
    assert set(zeroed) == {f"THR_STATUS_{t}" for t in ("PORT", "STBD", "VFWD", "VAFT")}
    for name, dt in zeroed.items():  # after the timeout, never before; in the first status frame past it
        assert timeout < dt <= timeout + STATUS_PERIOD_S + SLACK_S, (name, dt)
    assert kills["setpoints_after_kill"] == 0  # nobody else sent setpoints meanwhile


def test_the_station_shows_link_lost_from_the_link_when_the_vehicle_is_killed(kills) -> None:
    assert kills["mode_at_start"] == "disarmed" and kills["tls"] is True  # the bench's secured link
    assert "LINK LOST" in kills["banner_text"]
    assert kills["present_after_kill"] is False  # the vehicle's presence token went with its process
    assert kills["link_lost_after_s"] < 1.0


def test_a_restarted_vehicle_comes_back_disarmed_to_the_same_station_and_turns_nothing_until_armed(kills) -> None:
    assert kills["back_after_s"] < 60
    assert kills["mode_after_restart"] == ["disarmed", "waiting for the operator"]
    # 2 s disarmed: the new vehicle's setpoints on the bus, and every thruster's status
    assert kills["disarmed_setpoint_frames"] >= 40 and kills["disarmed_status_frames"] >= 40
    assert kills["disarmed_max_thrust_setpoint"] == 0.0
    assert kills["disarmed_max_speed_setpoint"] == 0.0 and kills["disarmed_max_speed_rad_s"] == 0.0
    steps = [s for s, _ in kills["steps"]]
    assert steps.index("armed again") < steps.index("thrusters turn after the re-arm (bus)")


def test_a_killed_world_leaves_the_vehicle_with_every_node_lost_and_zero_thrust(kills) -> None:
    assert set(kills["nodes_after_world_kill"].values()) == {"lost"} and len(kills["nodes_after_world_kill"]) == 8
    assert 1.0 <= kills["all_lost_after_s"] < 1.0 + 1.5  # lost_s = 1 s without a frame (hil/health.py)
    assert kills["thrust_after_world_kill"] == [0.0] * 4 and kills["tau_after_world_kill"] == [0.0] * 3
    assert kills["vehicle_link_up_after_world_kill"] is True  # the vehicle itself lives on and reports it


def test_every_process_of_the_kill_session_ended(kills) -> None:
    assert kills["left"] == []
    assert all(code is not None for code in kills["exit_codes"].values())
    assert kills["restart_stderr"] == ""  # the restarted vehicle ended cleanly (its record had a folder)
