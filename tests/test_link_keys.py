"""The key table, the protobuf messages and the config builder."""

import json
from pathlib import Path

import pytest

from drivers import proto
from drivers.link import keys
from drivers.link.config import LinkConfig, LinkSecurity, build_config
from hil.errors import ConfigError

DOC = Path(__file__).resolve().parents[1] / "docs" / "link.md"


def test_docs_table_is_the_keys_table():
    text = DOC.read_text()
    begin, end = "<!-- keys:begin -->\n", "<!-- keys:end -->"
    assert begin in text and end in text, "docs/link.md lost its keys markers"
    table = text.split(begin, 1)[1].split(end, 1)[0]
    assert table == keys.markdown_table(), "docs/link.md is out of date: paste keys.markdown_table()"


def test_every_key_is_under_the_vehicle_root_and_unique():
    names = [keys.key("v1", k.name) for k in keys.KINDS]
    assert len(set(names)) == len(names)
    assert all(n.startswith("snorkel/v1/") for n in names)


@pytest.mark.parametrize("bad", ["", "a/b", "a*", "x" * 65, "$z"])
def test_vehicle_id_must_be_one_chunk(bad):
    with pytest.raises(ConfigError, match="vehicle id"):
        keys.key(bad, "state")


def test_messages_round_trip():
    c = proto.Control(stamp_ns=1, step=7, dofs=[proto.DofControl(dof="yaw", controller="afsm", f_hat=0.5)])
    assert proto.Control.FromString(c.SerializeToString()) == c
    b = proto.BusStats(bad_frames_by_kind={"crc": 3})
    assert proto.BusStats.FromString(b.SerializeToString()).bad_frames_by_kind["crc"] == 3
    snap = proto.VehicleSnapshot(config_toml="x = 1", mode=proto.Mode(mode="disarmed"), control=c)
    assert proto.VehicleSnapshot.FromString(snap.SerializeToString()) == snap


def test_config_disables_discovery_and_shortens_lease():
    conf = build_config(LinkConfig("station", "v1", connect=("tcp/127.0.0.1:7447",)))
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    assert json.loads(conf.get_json("scouting/gossip/enabled")) is False
    assert json.loads(conf.get_json("transport/link/tx/lease")) == 500
    assert json.loads(conf.get_json("transport/link/rx/max_message_size")) == 256 * 1024
    assert json.loads(conf.get_json("listen/endpoints")) == []


def test_vehicle_acl_defaults_to_deny():
    sec = LinkSecurity(user="vehicle", password="p")
    conf = build_config(LinkConfig("vehicle", "v1", listen=("tcp/127.0.0.1:7447",), security=sec))
    assert json.loads(conf.get_json("access_control/default_permission")) == "deny"
    assert json.loads(conf.get_json("access_control/enabled")) is True


@pytest.mark.parametrize("ep", ["tcp/0.0.0.0:7447", "tcp/[::]:7447", "tcp/localhost", "http/127.0.0.1:1"])
def test_wildcard_or_malformed_endpoints_refused(ep):
    with pytest.raises(ConfigError, match="endpoint"):
        LinkConfig("vehicle", "v1", listen=(ep,))
