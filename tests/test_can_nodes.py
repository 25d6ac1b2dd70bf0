"""Sensor boards in processes of their own (hil/transport/external_nodes.py), without a bus:
a World with external boards plus one NodeReplica per board, the events passed through JSON as on
the bench channel, produce exactly the frames of the integrated World, step by step, faults included
(fault-signals: stuck, noise, bias, delay; fault-silence: silences). Lockstep parity rests on this."""

from __future__ import annotations

import json

import pytest

from drivers.can_codec import CanCodec
from hil.runner import Bench
from hil.transport.external_nodes import NodeReplica

SENSORS = ("gyro", "hmr3000", "pressure", "dvl")


@pytest.mark.parametrize("scenario", ["fault-signals", "fault-silence"])
def test_external_boards_send_exactly_the_integrated_frames(scenario):
    bench = Bench.load(scenario, "yaw=afsm")
    codec = CanCodec()
    ref, ext = bench.make_world(codec), bench.make_world(codec)
    ext.set_external(SENSORS)
    nodes = {n: NodeReplica(bench, codec, n) for n in SENSORS}
    sensor_msgs = {m for n in SENSORS for m in codec.messages_sent_by(n)}

    def split(frames):
        return [f for f in frames if f[0] in sensor_msgs], [f for f in frames if f[0] not in sensor_msgs]

    def played():
        ev = json.loads(json.dumps(ext.take_external_events()))  # as on the bench channel
        return [f for n in SENSORS for f in nodes[n].play(ev[n])]

    a_s, a_o = split(ref.start())
    b_s, b_o = split(ext.start())
    assert b_s == [] and a_o == b_o
    b_s = played()

    def key(f):
        return (f[0], json.dumps(f[1], sort_keys=True))

    assert sorted(a_s, key=key) == sorted(b_s, key=key)
    n_sensor = 0
    for k in range(bench.n_steps):
        sp = {i: 10.0 * ((k // 50) % 2) - 3.0 * i for i in range(4)}
        ref.apply_setpoints(sp, ref.t_s)
        ext.apply_setpoints(sp, ext.t_s)
        a_s, a_o = split(ref.advance())
        b_s, b_o = split(ext.advance())
        assert b_s == [] and a_o == b_o, k
        b_s = played()
        assert sorted(a_s, key=key) == sorted(b_s, key=key), k
        assert ref.state == ext.state
        n_sensor += len(a_s)
    assert n_sensor > 0.8 * bench.n_steps * 5


def test_only_sensor_boards_can_be_external():
    bench = Bench.load("paper-5.1-square")
    w = bench.make_world(CanCodec())
    with pytest.raises(ValueError, match="only sensor boards"):
        w.set_external(["thruster_port"])
