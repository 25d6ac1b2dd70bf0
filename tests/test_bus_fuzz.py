"""Fuzz: >= 100,000 definitely-bad frames at the vehicle and the world while a real-time scenario runs.

Inside the bus's namespace a rig starts `snorkel-hil vehicle` and `snorkel-hil world`
(--clock realtime, a 40 s copy of paper-5.1-square) and, from t = 4 s, sends 100,000 frames paced
at 4,500/s (never more than 5,000 in any second) on the same bus. Every frame is one that must be
rejected, of one of these kinds (counted by what was sent):

- unknown_id: a standard id the DBC does not define, any length 0..8;
- bad_dlc: a DBC id with a length 0..8 other than its DBC length;
- out_of_range: a DBC id, right length, one signal's raw value outside its [min, max];
- extended / remote / error: a 29-bit id, a remote request, an error frame (-> "bad_format").

On udp, a second rig sends datagrams that are not python-can frames at all (-> "not_can").

Every frame reaches both processes (multicast); a process drops ids it sends itself before
decoding (own-id filter, counted as own_dropped), so the expected count per process and kind is
what was sent with an id that process does not send. Then: nothing crashed (exit 0, no traceback,
the scenario ran all its steps), and per process
    sent_bad - counted_bad <= kernel drops of its socket(s)   and   counted <= sent per kind,
i.e. equality when the kernel dropped nothing (drops read from /proc/self/net/udp in the namespace
while the processes still run, and reported).
"""

from __future__ import annotations

import json
import random
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_bus_rig import (  # noqa: E402
    TRANSPORT,
    Pair,
    needs_bus,
    rig,
    rig_main,
    say_transport,
    short_scenario,
    udp_sockets,
    wait_for_frame,
)

N_FRAMES = 100_000
RATE_PER_S = 4_500
#: the run outlasts the fuzz (1 s after the vehicle's first setpoint, N_FRAMES / RATE_PER_S = 22 s, longer when
#: the sender falls behind on load)
FUZZ_RUN_S = 40.0
KINDS = ("unknown_id", "bad_dlc", "out_of_range", "extended", "remote", "error")
FORMAT_KINDS = ("extended", "remote", "error")  # FramePort counts these as "bad_format"


def make_frames(codec, n: int, seed: int):
    """n (kind, can.Message) that the codec/FramePort must reject."""
    import can

    rng = random.Random(seed)
    names = codec.message_names()
    known = {codec.frame_id(m) for m in names}
    unknown = [i for i in range(0x800) if i not in known]
    ranged = []  # (message, signal index) whose raw range is narrower than its integer type
    for m in names:
        spec = codec._spec(m)
        for i, s in enumerate(spec.signals):
            bits = 8 * __import__("struct").calcsize(s.fmt)
            signed = s.fmt.islower()
            lo, hi = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)
            if s.raw_lo > lo or s.raw_hi < hi:
                ranged.append((m, i, lo, hi))
    out = []
    for j in range(n):
        kind = KINDS[j % len(KINDS)]
        if kind == "unknown_id":
            fid = rng.choice(unknown)
            msg = can.Message(arbitration_id=fid, data=rng.randbytes(rng.randint(0, 8)), is_extended_id=False)
        elif kind == "bad_dlc":
            m = rng.choice(names)
            length = rng.choice([x for x in range(9) if x != codec.length(m)])
            msg = can.Message(arbitration_id=codec.frame_id(m), data=rng.randbytes(length), is_extended_id=False)
        elif kind == "out_of_range":
            m, i, lo, hi = rng.choice(ranged)
            spec = codec._spec(m)
            raws = [rng.randint(s.raw_lo, s.raw_hi) for s in spec.signals]
            s = spec.signals[i]
            choices = ([rng.randint(lo, s.raw_lo - 1)] if s.raw_lo > lo else []) + (
                [rng.randint(s.raw_hi + 1, hi)] if s.raw_hi < hi else []
            )
            raws[i] = rng.choice(choices)
            order = sorted(range(len(spec.signals)), key=lambda k: spec.signals[k].start)
            data = spec.struct.pack(*(raws[k] for k in order))
            msg = can.Message(arbitration_id=codec.frame_id(m), data=data, is_extended_id=False)
        elif kind == "extended":
            msg = can.Message(
                arbitration_id=rng.randint(0x800, (1 << 29) - 1),
                data=rng.randbytes(rng.randint(0, 8)),
                is_extended_id=True,
            )
        elif kind == "remote":
            msg = can.Message(
                arbitration_id=rng.choice(sorted(known) + unknown[:50]),
                is_remote_frame=True,
                dlc=rng.randint(0, 8),
                is_extended_id=False,
            )
        else:
            msg = can.Message(
                arbitration_id=rng.randint(0, 0x7FF),
                is_error_frame=True,
                data=rng.randbytes(rng.randint(0, 8)),
                is_extended_id=False,
            )
        out.append((kind, msg))
    return out


def expected_counts(frames, own_ids) -> dict[str, int]:
    """What a process with own ids `own_ids` must count, per FramePort kind."""
    exp: dict[str, int] = {}
    for kind, msg in frames:
        if msg.arbitration_id in own_ids:
            continue
        k = "bad_format" if kind in FORMAT_KINDS else kind
        exp[k] = exp.get(k, 0) + 1
    return exp


# ------------------------------------------------------------------ rig (inside the namespace)
def rig_fuzz(params: dict, tmp: Path) -> dict:

    from drivers.bus import open_bus
    from drivers.can_codec import CanCodec

    codec = CanCodec()
    frames = make_frames(codec, params["n"], params["seed"])
    scen = short_scenario("paper-5.1-square", tmp, params["duration_s"], name="fuzz-realtime")
    pair = Pair(scen, "yaw=afsm", "realtime", tmp)
    bus = None
    try:
        bus = open_bus(TRANSPORT, port=pair.port)
        # Fuzz once the vehicle is stepping (its setpoints on the bus), not after a fixed time: a
        # vehicle that hears nothing for 2.5 s while the world starts late on a loaded machine
        # reopens its bus handle, and frames queued on the old socket, with its drop counter, are
        # gone uncounted (seen in a fresh-clone make test: 4 564 frames short beyond the drops).
        setpoints = {codec.frame_id(m) for m in codec.message_names() if m.startswith("THR_SETPOINT")}
        wait_for_frame(bus, setpoints, what="setpoint of the vehicle (no run to fuzz)")
        time.sleep(params["start_s"])
        t0 = time.monotonic()
        per_second: dict[int, int] = {}
        due = t0
        for _kind, msg in frames:
            now = time.monotonic()
            if due > now:
                time.sleep(due - now)
            # no catching up after this sender was descheduled: never above the rate (a fresh-clone
            # make test under load sent 7 738 in one second catching up on a schedule fixed at t0)
            due = max(due, now) + 1.0 / params["rate"]
            bus.send(msg)
            sec = int(time.monotonic() - t0)
            per_second[sec] = per_second.get(sec, 0) + 1
        fuzz_s = time.monotonic() - t0
        # Let the processes drain their sockets: a frame still queued in the kernel when the drop
        # counters are read is neither counted nor dropped yet (a loaded machine reads late).
        drain_deadline = time.monotonic() + 10.0
        while True:
            time.sleep(0.2)
            sockets = {s: udp_sockets(p.pid) for s, p in pair.procs.items()}
            queued = sum(x["rx_queue"] for socks in sockets.values() for x in socks)
            if queued == 0 or time.monotonic() > drain_deadline:
                break
        alive_after_fuzz = {s: p.poll() is None for s, p in pair.procs.items()}
        rcs = pair.wait(params["duration_s"] + 30)
        own = {
            "world": frozenset().union(*(codec.frame_ids_sent_by(n) for n in codec.node_names() if n != "vehicle")),
            "vehicle": codec.frame_ids_sent_by("vehicle"),
        }
        return {
            "rc": rcs,
            "alive_after_fuzz": alive_after_fuzz,
            "fuzz_s": fuzz_s,
            "max_per_s": max(per_second.values()),
            "sent": {k: sum(1 for x, _ in frames if x == k) for k in KINDS},
            "expected": {s: expected_counts(frames, own[s]) for s in own},
            "stats": {s: pair.stats(s) for s in pair.procs},
            "sockets": sockets,
            "stderr": {s: pair.stderr(s) for s in pair.procs},
        }
    finally:
        if bus is not None:
            bus.shutdown()
        pair.stop()


def rig_garbage(params: dict, tmp: Path) -> dict:
    """udp only: datagrams on the bus's group/port that are not python-can frames at all."""
    import socket

    from drivers.bus import open_bus, udp_group
    from drivers.can_codec import CanCodec

    codec = CanCodec()
    scen = short_scenario("paper-5.1-square", tmp, params["duration_s"], name="garbage-realtime")
    pair = Pair(scen, "yaw=afsm", "realtime", tmp)
    rng = random.Random(3)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    bus = None
    try:
        # once both are on the bus (the vehicle's setpoints answer the world's SYNCs), not after a
        # fixed time: under load start-up took longer than 3 s, and datagrams sent before a socket
        # joined the group reached nobody (161 and 177 of 200 counted in a fresh-clone make test)
        bus = open_bus(TRANSPORT, port=pair.port)
        setpoints = {codec.frame_id(m) for m in codec.message_names() if m.startswith("THR_SETPOINT")}
        wait_for_frame(bus, setpoints, what="setpoint of the vehicle (no run to send garbage into)")
        bus.shutdown()
        bus = None
        time.sleep(params["start_s"])
        for _ in range(params["n"]):
            sock.sendto(rng.randbytes(rng.randint(1, 64)), (udp_group(), pair.port))
            time.sleep(1.0 / params["rate"])
        time.sleep(0.5)
        sockets = {s: udp_sockets(p.pid) for s, p in pair.procs.items()}
        rcs = pair.wait(params["duration_s"] + 30)
        return {
            "rc": rcs,
            "stats": {s: pair.stats(s) for s in pair.procs},
            "sockets": sockets,
            "stderr": {s: pair.stderr(s) for s in pair.procs},
        }
    finally:
        if bus is not None:
            bus.shutdown()
        sock.close()
        pair.stop()


RIGS = {"fuzz": rig_fuzz, "garbage": rig_garbage}


def test_generated_frames_are_all_rejected():
    """Without a bus: every generated frame is rejected by the codec / FramePort rules, per kind."""
    from drivers.can_codec import CanCodec, FrameError

    codec = CanCodec()
    frames = make_frames(codec, 6000, 7)
    for kind, msg in frames:
        if kind in FORMAT_KINDS:
            assert msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame
            continue
        with pytest.raises(FrameError) as e:
            codec.decode(msg.arbitration_id, bytes(msg.data))
        assert e.value.kind == kind


@pytest.mark.hil
@needs_bus
def test_fuzz_realtime_scenario(record_property):
    say_transport(record_property, f"{N_FRAMES} bad frames at {RATE_PER_S}/s during a {FUZZ_RUN_S:.0f} s realtime run")
    r = rig(
        __file__,
        "fuzz",
        {"n": N_FRAMES, "seed": 1, "rate": RATE_PER_S, "start_s": 1.0, "duration_s": FUZZ_RUN_S},
        timeout=150,
    )
    report = {
        "fuzz_s": r["fuzz_s"],
        "max_per_s": r["max_per_s"],
        "sent": r["sent"],
        "expected": r["expected"],
        "counted": {s: r["stats"][s].get("bad_frames") for s in r["stats"]},
        "kernel_drops": {s: sum(x["drops"] for x in socks) for s, socks in r["sockets"].items()},
        "sockets": r["sockets"],
        "vehicle_events": r["stats"]["vehicle"].get("events"),
        "steps": r["stats"]["vehicle"].get("steps"),
    }
    print(json.dumps(report, indent=1))
    for k in ("kernel_drops", "counted", "expected", "max_per_s"):
        record_property(k, json.dumps(report[k]))
    assert r["rc"] == {"vehicle": 0, "world": 0}, r["stderr"]
    assert all(r["alive_after_fuzz"].values())
    assert not any("Traceback" in e for e in r["stderr"].values()), r["stderr"]
    assert sum(r["sent"].values()) >= 100_000 and r["max_per_s"] <= 5000
    from hil.config import load_controllers

    assert r["stats"]["vehicle"]["steps"] == round(FUZZ_RUN_S / load_controllers().control_period_s)  # every step ran
    for side in ("vehicle", "world"):
        assert r["sockets"][side], f"{side}: no udp socket found to read drops from"
        counted, expected = r["stats"][side]["bad_frames"], r["expected"][side]
        drops = report["kernel_drops"][side]
        assert set(counted) - set(expected) <= {k for k, v in counted.items() if v == 0}, (side, counted)
        for k, v in expected.items():
            assert counted.get(k, 0) <= v, (side, k, counted, expected)
        missing = sum(expected.values()) - sum(counted.values())
        reopened = [e for e in (r["stats"][side].get("events") or []) if "reopening the bus handle" in e]
        assert 0 <= missing <= drops, (
            side,
            "bad frames not counted and not dropped by the kernel",
            f"bus handle reopened (its old socket's queue and drops are lost): {reopened}",
            missing,
            drops,
            counted,
            expected,
        )
        if drops == 0:
            assert {k: v for k, v in counted.items() if v} == expected


@pytest.mark.hil
@needs_bus
@pytest.mark.skipif(TRANSPORT != "udp", reason="datagrams that are not CAN frames exist only on the udp bus")
def test_non_can_datagrams_do_not_crash(record_property):
    """200 random datagrams (not python-can's msgpack) on the udp bus during a 15 s realtime run:
    both processes survive and run all steps; each one is a bad frame of kind "not_can" (counted,
    less what the kernel dropped), not a receive error: no reopen, the socket and its queue are kept."""
    say_transport(record_property, "200 garbage datagrams")
    r = rig(__file__, "garbage", {"n": 200, "rate": 50, "start_s": 1.0, "duration_s": 15.0}, timeout=90)
    bus = {s: r["stats"][s].get("bus", {}) for s in r["stats"]}
    print(json.dumps(bus))
    record_property("bus_stats", json.dumps(bus))
    assert r["rc"] == {"vehicle": 0, "world": 0}, r["stderr"]
    assert r["stats"]["vehicle"]["steps"] == 150
    for side in ("vehicle", "world"):
        drops = sum(x["drops"] for x in r["sockets"][side])
        # a reopen is allowed only where the vehicle saw 1 s without a valid frame (its process or
        # the world's starved by other load): never because of a garbage datagram
        silences = sum("bus silent" in e for e in r["stats"][side].get("events", []))
        assert bus[side]["receive_errors"] == 0 and bus[side]["reopens"] == silences, (bus, r["stats"][side])
        assert 200 - drops <= bus[side]["not_can"] <= 200, (side, bus, drops)
        assert r["stats"][side]["bad_frames"].get("not_can") == bus[side]["not_can"], r["stats"][side]


if __name__ == "__main__":
    rig_main(RIGS)
