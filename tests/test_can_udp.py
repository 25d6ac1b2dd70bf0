"""The udp bus's receive path (drivers/bus.py SnorkelUdpBus, BusHandle, FramePort):

- own frames are dropped by peeking the arbitration id in python-can's msgpack datagram, before
  unpacking it (the id peek agrees with python-can's pack_message for every id and timestamp);
- a datagram that is not a python-can frame is a bad frame (`not_can`), not a bus failure: no
  reopen, the frames queued behind it are still delivered;
- a real receive error is reported by FramePort.recv_or_report (what the world loop uses) instead
  of ending the loop.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import can
import pytest
from can.interfaces.udp_multicast.utils import pack_message

from drivers import netns
from drivers.bus import BusReceiveError, free_udp_port, peek_arbitration_id
from drivers.can_codec import CanCodec
from hil.transport.frames import FramePort

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
CAN_NS_OK = (
    os.geteuid() == 0 and subprocess.run(netns.private_netns_command(["true"]), capture_output=True).returncode == 0
)
needs_netns = pytest.mark.skipif(not CAN_NS_OK, reason="needs root, unshare and ip for a private network namespace")


@pytest.mark.parametrize("fid", [0, 1, 0x7F, 0x80, 0xFF, 0x100, 0x185, 0x7FF, 0x800, 0xFFFF, 0x10000, 0x1FFFFFFF])
@pytest.mark.parametrize("ts", [0.0, 1797157301.799679, -1.5])
def test_peek_matches_python_can_packing(fid, ts):
    ext = fid > 0x7FF
    m = can.Message(arbitration_id=fid, data=bytes(range(8)), is_extended_id=ext, timestamp=ts)
    assert peek_arbitration_id(pack_message(m)) == fid
    m = can.Message(arbitration_id=fid, is_remote_frame=True, dlc=3, is_extended_id=ext, timestamp=ts)
    assert peek_arbitration_id(pack_message(m)) == fid


def test_peek_gives_up_on_anything_else():
    assert peek_arbitration_id(b"") is None
    assert peek_arbitration_id(b"\x8b\xa9timestamp") is None
    assert peek_arbitration_id(os.urandom(200)[:1] + b"junk" * 50) is None


class _Raising:
    def recv(self, timeout=None):
        raise BusReceiveError("receive error on udp bus (error 1): simulated; bus reopened")


def test_recv_or_report_survives_a_receive_error():
    port = FramePort(_Raising(), CanCodec())
    with pytest.raises(BusReceiveError):
        port.recv(0.0)
    assert port.recv_or_report(0.0) is None
    assert port.events == ["receive error: receive error on udp bus (error 1): simulated; bus reopened"]


def run_in_private_netns(tmp_path: Path, script_text: str) -> dict:
    """Run ``script_text`` with a free udp port as argv[1] in a private network namespace; its last
    stdout line, as JSON."""
    script = tmp_path / "s.py"
    script.write_text(script_text)
    r = subprocess.run(
        netns.private_netns_command([sys.executable, str(script), str(free_udp_port())]),
        capture_output=True,
        text=True,
        env=ENV,
        timeout=60,
        cwd=ROOT,
    )
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


SCRIPT = textwrap.dedent("""
    import json, socket, sys, time
    from drivers.bus import BusHandle, udp_group
    from drivers.can_codec import CanCodec
    from hil.transport.frames import FramePort

    port = int(sys.argv[1])
    codec = CanCodec()
    own = codec.frame_ids_sent_by("gyro")
    rx = FramePort(BusHandle("udp", port=port, own_ids=own), codec)
    tx = BusHandle("udp", port=port)
    time.sleep(0.1)
    junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gyro = codec.encode("GYRO_RATES", dict(roll_rate_rad_s=0, pitch_rate_rad_s=0, yaw_rate_rad_s=0.5, step=1))
    tx.send_frame(codec.frame_id("GYRO_RATES"), gyro)                    # own id of rx: dropped before unpack
    for i in range(5):
        junk.sendto(b"not a CAN frame %d" % i, (udp_group(), port))      # 5 x not_can
    junk.sendto(b"\\x81\\xa1a\\x01", (udp_group(), port))               # valid msgpack, not a can.Message
    tx.send_frame(codec.frame_id("SYNC"), codec.encode("SYNC", {"step": 1, "frames_in_step": 0, "period_ms": 100}))
    got = []
    while (r := rx.recv(0.5)) is not None or len(got) < 1:
        if r is not None:
            got.append(r[0])
        if len(got) >= 1:
            break
    print(json.dumps({"got": got, "bad": rx.bad.as_dict(), "bus": rx.handle.stats(),
                      "bus_dropped_before_unpack": rx.handle.bus.dropped, "filter_dropped": rx.handle.filter.dropped,
                      "cls": type(rx.handle.bus).__mro__[1].__name__, "transport": rx.handle.transport}))
""")


@needs_netns
def test_udp_drops_own_before_unpack_and_counts_non_can(tmp_path):
    res = run_in_private_netns(tmp_path, SCRIPT)
    assert res["cls"] == "UdpMulticastBus" and res["transport"] == "udp"  # python-can's interface underneath
    assert res["got"] == ["SYNC"], res  # the frame queued behind the junk
    assert res["bad"]["not_can"] == 6 and res["bus"]["not_can"] == 6
    assert res["bus"]["reopens"] == 0 and res["bus"]["receive_errors"] == 0
    assert res["bus_dropped_before_unpack"] == 1 and res["filter_dropped"] == 0 and res["bus"]["own_dropped"] == 1


def test_fast_send_writes_exactly_what_python_can_packs():
    """BusHandle.send_frame on udp skips can.Message and the msgpack map: the datagram is byte for
    byte pack_message(can.Message(...)) for every DBC id and every length 0..8."""
    from drivers.bus import _udp_bus_class

    class Sink:
        def __init__(self):
            self.out = []

        def send(self, data, timeout=None):
            self.out.append(data)

    bus = object.__new__(_udp_bus_class())  # no socket: only the packing is under test
    bus._templates, bus._multicast = {}, Sink()
    codec = CanCodec()
    ids = sorted({codec.frame_id(m) for m in codec.message_names()} | {0, 0x7F, 0x80, 0xFF, 0x100, 0x7FF})
    for fid in ids:
        for n in range(9):
            for data in (bytes(n), bytes(range(0xA0, 0xA0 + n)), os.urandom(n)):
                bus.send_data_frame(fid, data)
                want = pack_message(can.Message(arbitration_id=fid, data=data, is_extended_id=False, is_fd=False))
                assert bus._multicast.out[-1] == want, (hex(fid), data)


REOPEN_SCRIPT = textwrap.dedent("""
    import json, socket, sys, time
    from drivers.bus import BusHandle, udp_group
    from drivers.can_codec import CanCodec
    from hil.transport.frames import FramePort

    port = int(sys.argv[1])
    codec = CanCodec()
    rx = FramePort(BusHandle("udp", port=port), codec)
    sock = rx.handle.bus._multicast._socket
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)    # small: a burst overflows it
    tx = BusHandle("udp", port=port)
    junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    time.sleep(0.1)
    for i in range(3):
        tx.send_frame(codec.frame_id("SYNC"), codec.encode("SYNC", {"step": i, "frames_in_step": 0, "period_ms": 100}))
    junk.sendto(b"not a CAN frame", (udp_group(), port))
    time.sleep(0.05)
    queued = rx.handle.bus.kernel_drops()
    late = codec.encode("SYNC", {"step": 100, "frames_in_step": 0, "period_ms": 100})
    for i in range(400):                                           # overflow the 4 kB queue
        tx.send_frame(codec.frame_id("SYNC"), late)
    time.sleep(0.05)
    drops = rx.handle.bus.kernel_drops()
    rx.handle.reopen()
    steps = []
    while (r := rx.recv(0.2)) is not None:
        steps.append(int(r[1]["step"]))
    print(json.dumps({"steps_first": steps[:3], "received": len(steps), "drops_before_close": drops,
                      "drops_while_queued": queued, "bad": rx.bad.as_dict(), "bus": rx.handle.stats()}))
""")


@needs_netns
def test_a_reopen_loses_nothing_the_old_socket_had_queued_and_keeps_its_kernel_drops(tmp_path):
    """What a reopen (the vehicle's 'bus silent' rule, a receive error) used to discard: the old
    socket's queued frames and bad datagrams, and its kernel drop counter with it."""
    res = run_in_private_netns(tmp_path, REOPEN_SCRIPT)
    assert res["steps_first"] == [0, 1, 2], res  # in order, ahead of anything the new socket heard
    assert res["bad"]["not_can"] == 1 and res["bus"]["not_can"] == 1
    assert res["drops_while_queued"] == 0 and res["drops_before_close"] > 0, res
    assert res["bus"]["closed_kernel_drops"] == res["drops_before_close"]
    # every one of the 403 frames was either delivered or a counted kernel drop
    assert res["received"] + res["drops_before_close"] == 403, res
    assert res["bus"]["reopens"] == 1
