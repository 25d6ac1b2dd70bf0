"""Bus factory and network namespaces: udp frames cross processes only inside a private namespace.

Every udp bus here is opened inside a network namespace whose only interface
is lo (nothing leaves the machine); each test uses its own port, and ends the
processes and namespaces it starts.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
import uuid
from pathlib import Path

import can
import pytest

from drivers import netns
from drivers.bus import (
    BusHandle,
    OwnIdFilter,
    bus_transport_name,
    free_udp_port,
    open_bus,
    resolve_kind,
    udp_group,
    vcan_available,
)
from hil.errors import SnorkelError

ROOT = Path(__file__).resolve().parents[1]
CAN_NS_OK = (
    os.geteuid() == 0
    and shutil.which("unshare")
    and shutil.which("ip")
    and subprocess.run(netns.private_netns_command(["true"]), capture_output=True).returncode == 0
)
needs_netns = pytest.mark.skipif(not CAN_NS_OK, reason="needs root, unshare and ip for a private network namespace")
ENV = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")


def _net_ns_inodes() -> set[int]:
    """Network namespace inodes of every process on the host."""
    out = set()
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                out.add(os.stat(p / "ns" / "net").st_ino)
            except OSError:
                pass
    return out


# --------------------------------------------------------------------------- pure helpers


def test_own_id_filter_drops_only_own_ids():
    f = OwnIdFilter({0x201, 0x710})
    msgs = [can.Message(arbitration_id=i, data=b"\0") for i in (0x201, 0x185, 0x710, 0x080)]
    assert [m.arbitration_id for m in msgs if f.keep(m)] == [0x185, 0x080]
    assert f.dropped == 2
    f.add([0x185])
    assert not f(msgs[1])


def test_free_udp_port_and_group():
    ports = {free_udp_port() for _ in range(5)}
    assert all(1024 <= p < 65536 for p in ports) and len(ports) >= 2
    assert udp_group() == "239.74.163.2"  # from the DBC attribute SnorkelUdpGroup


def test_resolve_kind():
    assert resolve_kind("auto") == ("vcan" if vcan_available() else "udp")
    assert resolve_kind("socketcan") == "socketcan"
    with pytest.raises(SnorkelError, match="expected one of"):
        resolve_kind("ethernet")


def test_udp_in_default_namespace_is_refused():
    if netns.in_private_netns():
        pytest.skip("the suite itself runs in a private namespace; see the unshare variant below")
    assert not netns.in_private_netns()
    with pytest.raises(SnorkelError, match="private network namespace") as err:
        open_bus("udp", port=free_udp_port())
    assert "vcan-up" in str(err.value) and "--bus udp" in str(err.value)
    # and in a separate process, through the command line, without --bus udp re-exec (allow nothing)
    r = subprocess.run(
        [sys.executable, "-c", "from drivers.bus import open_bus; open_bus('udp', port=45999)"],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=30,
    )
    assert r.returncode == 1 and "refusing to open a udp_multicast CAN bus" in r.stderr


@needs_netns
def test_namespace_without_multicast_route_is_not_private():
    code = (
        "from drivers import netns; from drivers.bus import open_bus; print(netns.in_private_netns()); "
        "open_bus('udp', port=45998)"
    )
    r = subprocess.run(
        ["unshare", "--net", "--", sys.executable, "-c", code], capture_output=True, text=True, env=ENV, timeout=30
    )
    assert r.stdout.strip() == "False" and "refusing" in r.stderr


# --------------------------------------------------------------------------- two processes in a private namespace

SENDER = textwrap.dedent("""
    import json, os, subprocess, sys, time
    import can
    from drivers import netns
    from drivers.bus import BusHandle, BusReceiveError, bus_transport_name
    from drivers.can_codec import CanCodec

    port = int(sys.argv[1])
    assert netns.in_private_netns(), netns.interfaces()
    codec = CanCodec()
    # the receiver: the real command line, a child process in the same namespace
    dump = subprocess.Popen([sys.executable, "-m", "drivers.cli", "candump", "--bus", "udp", "--port", str(port),
                             "--decode", "-n", "4", "--timeout", "10"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert "listening on udp" in dump.stderr.readline()
    # a second listener of ours, to count what the sender's own handle hears
    # the world process hosts the world and the 8 board nodes: it drops every id any of them sends
    world = BusHandle("udp", port=port, own_ids=set().union(
        *(codec.frame_ids_sent_by(n) for n in codec.node_names() if n != "vehicle")))
    vehicle = BusHandle("udp", port=port, own_ids=codec.frame_ids_sent_by("vehicle"))
    time.sleep(0.2)
    frames = [
        ("PRESSURE_DEPTH", {"depth_m": 2.02, "heave_velocity_m_s": -0.126, "step": 7}),
        ("SYNC", {"step": 7, "frames_in_step": 3, "period_ms": 100}),
        ("HEARTBEAT_WORLD", {"state": 5}),
    ]
    for name, sig in frames:
        world.send_frame(codec.frame_id(name), codec.encode(name, sig))
    world.bus.send(can.Message(arbitration_id=0x187, data=b"\\x00" * 7, is_extended_id=False))  # bad DLC
    got = []
    while (m := vehicle.recv(1.0)) is not None:
        got.append(codec.decode(m.arbitration_id, bytes(m.data))[0] if m.dlc != 7 else "bad")
    own = world.recv(0.3)  # world hears only its own ids: all dropped
    # receive error -> reopen -> still works
    def broken(timeout=None):
        raise can.CanOperationError("simulated")
    world.bus.recv = broken
    try:
        world.recv(0.1)
        reopen_error = None
    except BusReceiveError as err:
        reopen_error = str(err)
    vehicle.send_frame(codec.frame_id("THR_SETPOINT_PORT"),
                       codec.encode("THR_SETPOINT_PORT", {"thrust_setpoint_N": 1.5, "step": 7}))
    after = world.recv(1.0)
    out, err = dump.communicate(timeout=15)
    print(json.dumps({
        "netns_inode": os.stat("/proc/self/ns/net").st_ino, "transport": bus_transport_name(world),
        "vehicle_got": got, "world_own": None if own is None else own.arbitration_id,
        "world_dropped": world.own_dropped, "reopen_error": reopen_error, "world_stats": world.stats(),
        "after_reopen": None if after is None else codec.decode(after.arbitration_id, bytes(after.data)),
        "dump_rc": dump.returncode, "dump": out.splitlines(), "dump_err": err,
    }))
    world.shutdown(); vehicle.shutdown()
""")


@needs_netns
def test_two_processes_exchange_frames_in_a_private_namespace(tmp_path):
    from test_can_udp import run_in_private_netns

    before = _net_ns_inodes()
    res = run_in_private_netns(tmp_path, SENDER)
    assert res["transport"] == "udp"
    assert res["vehicle_got"] == ["PRESSURE_DEPTH", "SYNC", "HEARTBEAT_WORLD", "bad"]
    assert res["world_own"] is None and res["world_dropped"] == 4  # the world dropped its own 4 frames
    assert "bus reopened" in res["reopen_error"] and res["world_stats"]["reopens"] == 1
    assert res["after_reopen"] == ["THR_SETPOINT_PORT", {"thrust_setpoint_N": 1.5, "step": 7}]
    assert res["dump_rc"] == 0
    dump = res["dump"]
    assert len(dump) == 4
    assert "187   [6]  28 00 F3 FF 07 00" in dump[0]
    assert "PRESSURE_DEPTH depth_m=2 heave_velocity_m_s=-0.13 step=7" in dump[0]
    assert "SYNC step=7 frames_in_step=3 period_ms=100" in dump[1]
    assert "HEARTBEAT_WORLD state=operational" in dump[2]
    assert "!bad_dlc" in dump[3] and "expected DLC 6, got 7" in dump[3]
    assert "bad frames {'unknown_id': 0, 'bad_dlc': 1, 'out_of_range': 0}" in res["dump_err"]
    # the anonymous namespace died with its processes
    assert res["netns_inode"] not in before and res["netns_inode"] not in _net_ns_inodes()


@needs_netns
def test_candump_reexecs_itself_into_a_private_namespace():
    if netns.in_private_netns():
        pytest.skip("already in a private namespace")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "drivers.cli",
            "candump",
            "--bus",
            "udp",
            "--port",
            str(free_udp_port()),
            "--timeout",
            "0.3",
        ],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=30,
        cwd=ROOT,
    )
    assert r.returncode == 0, r.stderr
    assert "entering a private network namespace" in r.stderr and "listening on udp" in r.stderr


@needs_netns
def test_named_namespace_shared_by_two_commands_and_deleted():
    name = f"snorkel-test-{uuid.uuid4().hex[:8]}"
    port = free_udp_port()
    dump = None
    try:
        netns.create_named_netns(name)
        netns.create_named_netns(name)  # idempotent
        assert netns.named_netns_exists(name)
        dump = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "drivers.cli",
                "candump",
                "--bus",
                "udp",
                "--port",
                str(port),
                "--netns",
                name,
                "--decode",
                "-n",
                "1",
                "--timeout",
                "10",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=ENV,
            cwd=ROOT,
        )
        assert "listening on udp" in dump.stderr.readline()
        code = textwrap.dedent(f"""
            from drivers.bus import BusHandle
            from drivers.can_codec import CanCodec
            c = CanCodec()
            with BusHandle("udp", port={port}) as h:
                h.send_frame(c.frame_id("GYRO_RATES"), c.encode("GYRO_RATES", dict(
                    roll_rate_rad_s=0.1, pitch_rate_rad_s=-0.2, yaw_rate_rad_s=1.234, step=9)))
        """)
        r = subprocess.run(
            ["ip", "netns", "exec", name, sys.executable, "-c", code],
            capture_output=True,
            text=True,
            env=ENV,
            timeout=30,
            cwd=ROOT,
        )
        assert r.returncode == 0, r.stderr
        out, err = dump.communicate(timeout=15)
        assert dump.returncode == 0, err
        assert "GYRO_RATES roll_rate_rad_s=0.100182 pitch_rate_rad_s=-0.200364 yaw_rate_rad_s=1.23395 step=9" in out
    finally:
        if dump is not None and dump.poll() is None:
            dump.kill()
            dump.wait()
        netns.delete_named_netns(name)
    assert not netns.named_netns_exists(name)
    assert name not in subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout


# --------------------------------------------------------------------------- vcan (CI)


@pytest.mark.skipif(not vcan_available() and os.environ.get("SNORKEL_BUS") != "vcan", reason="no vcan0 here")
def test_vcan_exchange_and_transport_name():
    assert vcan_available(), "SNORKEL_BUS=vcan but vcan0 is missing: run sudo scripts/vcan-up"
    with BusHandle("vcan") as a, BusHandle("vcan", own_ids={0x123}) as b:
        assert bus_transport_name(a) == "vcan" and a.transport == "vcan"
        a.send_frame(0x185, bytes(range(8)))
        b.send_frame(0x123, b"\x01")
        m = b.recv(1.0)
        assert m is not None and m.arbitration_id == 0x185 and bytes(m.data) == bytes(range(8))
        assert a.recv(1.0).arbitration_id == 0x123
        assert b.recv(0.2) is None
    bus = open_bus("auto")
    try:
        assert bus_transport_name(bus) == "vcan"
    finally:
        bus.shutdown()


def test_no_named_test_namespaces_left():
    left = [
        n
        for n in subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout.split()
        if n.startswith("snorkel-test-")
    ]
    assert left == []
