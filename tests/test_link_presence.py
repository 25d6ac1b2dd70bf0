"""Presence through liveliness: a cut tether is noticed within 1 s on both sides."""

import time

import pytest
from link_rig import LinkRig

from drivers.link.presence import PresenceWatcher, declare_presence

pytestmark = pytest.mark.timeout(60)


@pytest.mark.parametrize("reset", [False, True], ids=["silent-cut", "reset-cut"])
def test_cut_detected_within_1s_and_restore_rejoins(reset):
    with LinkRig() as rig:
        station = rig.open("station")
        v_token = declare_presence(rig.vehicle, rig.vehicle_id, "vehicle")
        s_token = declare_presence(station, rig.vehicle_id, "station")
        sees_vehicle = PresenceWatcher(station, rig.vehicle_id, "vehicle")
        sees_station = PresenceWatcher(rig.vehicle, rig.vehicle_id, "station")
        assert sees_vehicle.wait(True, 5.0) and sees_station.wait(True, 5.0)
        t0 = time.monotonic()
        rig.tether.cut(reset=reset)
        assert sees_vehicle.wait(False, 1.0), "station did not notice the vehicle leave within 1 s"
        assert sees_station.wait(False, 1.0 - (time.monotonic() - t0) + 0.05)
        assert sees_vehicle.last_change_s - t0 <= 1.0
        assert sees_station.last_change_s - t0 <= 1.0
        rig.tether.restore()
        assert sees_vehicle.wait(True, 3.0) and sees_station.wait(True, 3.0)
        for x in (sees_vehicle, sees_station, v_token, s_token):
            x.close() if hasattr(x, "close") else x.undeclare()


def test_control_socket_cuts_and_restores():
    from drivers.link.tether_control import ControlServer, control

    with LinkRig() as rig:
        ctl = ControlServer(rig.tether)
        port = ctl.start()
        assert control("127.0.0.1", port, "cut")["cut"] is True
        assert control("127.0.0.1", port, "set latency_ms=50")["impairment"]["latency_ms"] == 50.0
        assert control("127.0.0.1", port, "bogus")["ok"] is False
        assert control("127.0.0.1", port, "restore")["cut"] is False
