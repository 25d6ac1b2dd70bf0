"""Command / reply over the tether: applied, rejected, idempotent, garbage dropped and counted."""

import pytest
from link_rig import LinkRig

from drivers import proto
from drivers.link.commands import CommandClient, CommandServer
from hil.errors import LinkError

pytestmark = pytest.mark.timeout(60)


class RecordingHandler:
    """A command handler for the transport test (not a vehicle: the station is tested against the real
    one): records what it applied, rejects one made-up case, raises on another."""

    def __init__(self):
        self.applied = []
        self.controller = {"surge": "pi"}

    def handle(self, cmd):
        kind = cmd.WhichOneof("kind")
        if kind == "select_controller":
            sc = cmd.select_controller
            if sc.controller not in ("pi", "sm", "afsm", "afsm-aw"):
                return False, f"controller: expected pi|sm|afsm|afsm-aw, but got {sc.controller!r}"
            self.controller[sc.dof] = sc.controller
        elif kind == "set_gain" and cmd.set_gain.value < 0:
            raise RuntimeError("boom")
        self.applied.append(cmd.id)
        return True, "ok"


@pytest.fixture
def link():
    fake = RecordingHandler()
    with LinkRig() as rig:
        server = CommandServer(rig.vehicle, rig.vehicle_id, fake.handle)
        client = CommandClient(rig.open("station"), rig.vehicle_id)
        # first contact: the client retries until the route to the queryable exists
        assert client.send(proto.Command(marker=proto.Marker(text="hello")), timeout_s=5.0).applied
        yield fake, server, client
        server.close()


def test_valid_command_applied(link):
    fake, server, client = link
    reply = client.send(proto.Command(select_controller=proto.SelectController(dof="surge", controller="afsm")))
    assert reply.applied and reply.vehicle_time_ns > 0
    assert fake.controller["surge"] == "afsm"


def test_invalid_command_rejected_with_reason_and_nothing_changed(link):
    fake, server, client = link
    reply = client.send(proto.Command(select_controller=proto.SelectController(dof="surge", controller="lqr")))
    assert not reply.applied and "lqr" in reply.reason
    assert fake.controller["surge"] == "pi"
    assert server.stats.rejected == 1


def test_retried_id_returns_first_reply_without_reapplying(link):
    fake, server, client = link
    cmd = proto.Command(id="fixed-id-1", arm=proto.Arm())
    first = client.send(cmd)
    again = client.send(cmd)
    assert first.applied and again.applied and again.duplicate and not first.duplicate
    assert again.vehicle_time_ns == first.vehicle_time_ns
    assert fake.applied.count("fixed-id-1") == 1
    assert server.stats.duplicates == 1


@pytest.mark.parametrize(
    "payload, reason",
    [
        (b"\xff\xff\xff\xff", "malformed"),
        (b"\x0a\x02id", "unknown command kind"),  # id set, no kind
        (proto.Command(arm=proto.Arm()).SerializeToString(), "without id"),
        (b"\x0a" + b"\x7f" + b"x" * 127 + b"\x00" * 2000, "exceeds"),
    ],
)
def test_garbage_rejected_and_counted(link, payload, reason):
    fake, server, client = link
    before = len(fake.applied)
    reply = client.send_raw(payload)
    assert not reply.applied and reason in reply.reason
    assert server.stats.dropped_garbage == 1
    assert len(fake.applied) == before


def test_handler_failure_rejects_and_surfaces(link):
    fake, server, client = link
    reply = client.send(proto.Command(set_gain=proto.SetGain(dof="yaw", name="kp", value=-1)))
    assert not reply.applied and "internal error" in reply.reason
    with pytest.raises(LinkError, match="boom"):
        server.check()


def test_no_vehicle_times_out_and_says_so():
    with LinkRig() as rig:
        client = CommandClient(rig.open("station"), rig.vehicle_id)
        with pytest.raises(LinkError, match=r"no reply within 0.5s"):
            client.send(proto.Command(arm=proto.Arm()), timeout_s=0.5)
