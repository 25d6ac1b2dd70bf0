"""TLS + usrpwd + ACL: refused without the right identity; a viewer can read but not command."""

import dataclasses
import stat

import pytest
from link_rig import LinkRig, wait_for

from drivers import proto
from drivers.link.commands import CommandClient, CommandServer
from drivers.link.impairment import Impairment
from drivers.link.presence import PresenceWatcher, declare_presence
from drivers.link.security import USERS, ensure_bench_secrets
from drivers.link.telemetry import TelemetryPublisher, TelemetrySubscriber
from hil.errors import LinkError

pytestmark = pytest.mark.timeout(90)


@pytest.fixture(scope="module")
def secrets(tmp_path_factory):
    return ensure_bench_secrets(tmp_path_factory.mktemp("secrets"))


def _client_sec(secrets, role, **changes):
    # connecting roles do not get the vehicle's password dictionary
    return dataclasses.replace(secrets.for_role(role), dictionary_file=None, **changes)


@pytest.fixture
def secure(secrets):
    seen = []
    with LinkRig(proto="tls", vehicle_security=secrets.for_role("vehicle")) as rig:
        server = CommandServer(rig.vehicle, rig.vehicle_id, lambda c: (seen.append(c.id), (True, "ok"))[1])
        token = declare_presence(rig.vehicle, rig.vehicle_id, "vehicle")
        yield rig, server, seen
        token.undeclare()
        server.close()


def test_secrets_are_private_and_reused(secrets, tmp_path):
    again = ensure_bench_secrets(secrets.folder)
    assert again.passwords == secrets.passwords
    assert stat.S_IMODE(secrets.vehicle_key.stat().st_mode) == 0o600
    assert len(set(secrets.passwords.values())) == len(USERS)


def test_station_commands_over_tls(secure, secrets):
    rig, server, seen = secure
    client = CommandClient(rig.open("station", security=_client_sec(secrets, "station")), rig.vehicle_id)
    reply = client.send(proto.Command(arm=proto.Arm()), timeout_s=5.0)
    assert reply.applied and seen == [reply.id]


def test_tls_through_tether_with_latency_and_cut(secrets):
    with LinkRig(
        proto="tls", vehicle_security=secrets.for_role("vehicle"), impairment=Impairment(latency_ms=50.0)
    ) as rig:
        token = declare_presence(rig.vehicle, rig.vehicle_id, "vehicle")
        watcher = PresenceWatcher(
            rig.open("station", security=_client_sec(secrets, "station")), rig.vehicle_id, "vehicle"
        )
        assert watcher.wait(True, 5.0)
        rig.tether.cut()
        assert watcher.wait(False, 1.0)
        rig.tether.restore()
        assert watcher.wait(True, 5.0)
        watcher.close()
        token.undeclare()


@pytest.mark.parametrize("how", ["wrong-password", "unknown-user", "no-ca", "plain-tcp"])
def test_refused(secure, secrets, how):
    rig, server, seen = secure
    sec = _client_sec(secrets, "station")
    connect = None
    if how == "wrong-password":
        sec = dataclasses.replace(sec, password="not-the-password")
    elif how == "unknown-user":
        sec = dataclasses.replace(sec, user="mallory")
    elif how == "no-ca":
        sec = dataclasses.replace(sec, ca_cert=None)
        connect = (rig.tether_endpoint,)
    elif how == "plain-tcp":
        connect = (rig.tether_endpoint.replace("tls/", "tcp/"),)
    # no-ca: LinkConfig refuses a TLS connect without a CA, so open with no security at all
    # to show that Zenoh refuses too; plain-tcp: no TLS, no credentials
    session = rig.open("station", connect=connect, security=None if how in ("no-ca", "plain-tcp") else sec)
    watcher = PresenceWatcher(session, rig.vehicle_id, "vehicle")
    assert not watcher.wait(True, 1.5), f"{how}: the session reached the vehicle"
    assert session.info.peers_zid() == []
    with pytest.raises(LinkError, match="no reply within"):
        CommandClient(session, rig.vehicle_id).send(proto.Command(arm=proto.Arm()), timeout_s=0.5)
    assert seen == []
    watcher.close()


def test_viewer_reads_telemetry_but_its_command_is_never_seen(secure, secrets):
    rig, server, seen = secure
    viewer = rig.open("viewer", security=_client_sec(secrets, "viewer"))
    got = []
    sub = TelemetrySubscriber(viewer, rig.vehicle_id, "state", got.append)
    pub = TelemetryPublisher(rig.vehicle, rig.vehicle_id)
    assert wait_for(lambda: (pub.put("state", proto.VehicleState(depth_m=1.5)), bool(got))[1], 5.0, 0.05)
    assert got[0].depth_m == 1.5
    with pytest.raises(LinkError, match=r"no reply within 1s"):
        CommandClient(viewer, rig.vehicle_id).send(proto.Command(arm=proto.Arm()), timeout_s=1.0)
    assert seen == [] and server.stats.received == 0
    sub.close()
