"""Nothing leaves the machine unless --allow-lan: listen addresses of the link and the tether, and
LinkConfig.extra cannot turn scouting, gossip or a LAN listen back on (drivers/link/addresses.py)."""

from __future__ import annotations

import json
import socket

import pytest

from drivers.cli import EXIT_USAGE, main
from drivers.errors import ConfigError
from drivers.link.config import LinkConfig, build_config
from drivers.link.tether import Tether

LAN_HOSTS = ["0.0.0.0", "[::]", "192.168.1.20", "10.77.0.1", "[fe80::1]", "example.org"]


@pytest.mark.parametrize("host", LAN_HOSTS)
def test_link_listen_on_a_wildcard_or_lan_address_is_refused_naming_allow_lan(host):
    with pytest.raises(ConfigError, match=r"--allow-lan") as err:
        LinkConfig("vehicle", "v1", listen=(f"tcp/{host}:7447",))
    assert host.strip("[]") in str(err.value)


@pytest.mark.parametrize("host", ["127.0.0.1", "127.0.0.5", "[::1]", "localhost"])
def test_link_listen_on_loopback_is_accepted(host):
    conf = build_config(LinkConfig("vehicle", "v1", listen=(f"tcp/{host}:7447",)))
    assert json.loads(conf.get_json("listen/endpoints")) == [f"tcp/{host}:7447"]


def test_allow_lan_lets_the_link_listen_on_an_interface_or_wildcard():
    for host in ("0.0.0.0", "192.168.1.20"):
        conf = build_config(LinkConfig("vehicle", "v1", listen=(f"tcp/{host}:7447",), allow_lan=True))
        assert json.loads(conf.get_json("listen/endpoints")) == [f"tcp/{host}:7447"]


@pytest.mark.parametrize(
    "extra",
    [
        {"scouting.multicast.enabled": True},
        {"scouting/multicast/enabled": True},
        {"scouting": {"multicast": {"enabled": True}, "gossip": {"enabled": False}}},
        {"scouting.gossip.enabled": True},
        {"listen.endpoints": ["tcp/0.0.0.0:7447"]},
        {"listen": {"endpoints": ["tcp/10.0.0.3:7447"]}},
        {"listen.endpoints": {"peer": ["tcp/0.0.0.0:7447"]}},
    ],
)
def test_extra_cannot_turn_scouting_gossip_or_a_lan_listen_back_on(extra):
    lc = LinkConfig("vehicle", "v1", listen=("tcp/127.0.0.1:7447",), extra=extra)
    with pytest.raises(ConfigError, match=r"allow-lan"):
        build_config(lc)


def test_extra_with_allow_lan_may_turn_gossip_on_and_harmless_extra_is_kept():
    conf = build_config(
        LinkConfig(
            "vehicle", "v1", listen=("tcp/127.0.0.1:7447",), allow_lan=True, extra={"scouting.gossip.enabled": True}
        )
    )
    assert json.loads(conf.get_json("scouting/gossip/enabled")) is True
    conf = build_config(
        LinkConfig("vehicle", "v1", listen=("tcp/127.0.0.1:7447",), extra={"transport.link.tx.lease": 900})
    )
    assert json.loads(conf.get_json("transport/link/tx/lease")) == 900
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False


@pytest.mark.parametrize("host", ["0.0.0.0", "192.168.1.20"])
def test_tether_refuses_a_lan_listen_without_allow_lan(host):
    with pytest.raises(ConfigError, match="--allow-lan"):
        Tether(f"tcp/{host}:0", "tcp/127.0.0.1:7447")


def test_tether_with_allow_lan_binds_the_wildcard_and_without_it_only_loopback():
    t = Tether("tcp/0.0.0.0:0", "tcp/127.0.0.1:9", allow_lan=True).start()
    try:
        assert t.endpoint.startswith("tcp/0.0.0.0:")
    finally:
        t.stop()
    t = Tether("tcp/127.0.0.1:0", "tcp/127.0.0.1:9").start()
    try:
        port = int(t.endpoint.rsplit(":", 1)[1])
        with socket.create_connection(("127.0.0.1", port), timeout=2):
            pass
    finally:
        t.stop()


def test_tether_command_with_a_wildcard_listen_exits_2_naming_allow_lan(capsys):
    assert main(["tether", "--listen", "tcp/0.0.0.0:7448", "--forward", "tcp/127.0.0.1:7447"]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "0.0.0.0" in err and "--allow-lan" in err and "Traceback" not in err


def test_sil_with_a_lan_link_listen_exits_2_and_station_with_a_wildcard_connect_exits_2(capsys):
    assert main(["sil", "--vehicle-id", "v", "--link-listen", "tcp/192.168.3.4:7447"]) == EXIT_USAGE
    assert "192.168.3.4" in capsys.readouterr().err
    assert main(["station", "--connect", "tcp/0.0.0.0:7448"]) == EXIT_USAGE
    assert "wildcard" in capsys.readouterr().err


def test_the_vehicle_link_refuses_a_wildcard_listen_unless_allow_lan():
    from drivers.link.loopback import free_port, unique_vehicle_id
    from hil.vehicle_link import VehicleLink

    vid = unique_vehicle_id("lan")
    with pytest.raises(ConfigError, match="--allow-lan"):
        VehicleLink(vid, f"tcp/0.0.0.0:{free_port()}", True, 10.0, 0.1)
    link = VehicleLink(vid, f"tcp/0.0.0.0:{free_port()}", True, 10.0, 0.1, allow_lan=True)
    link.close()
