"""SIGSTOP the vehicle for 3 s mid-scenario (real time): no thruster keeps running.

Inside the bus's namespace a rig runs world and vehicle (--clock realtime, 24 s copy of
paper-5.1-square) with a listener on the same bus that timestamps every THR_SETPOINT and
THR_STATUS frame. At t = 8 s it SIGSTOPs the vehicle, at 11 s SIGCONTs it. Checks:

- every thruster node zeroes its propeller-speed setpoint and raises the timeout bit within
  setpoint_timeout_s (configs/thrusters.toml, 0.3 s) of the last setpoint frame, as seen on the bus
  in the next 100 ms status frame (<= 0.4 s); the true propeller then spins down;
- after SIGCONT the vehicle sends setpoints again, the timeout bits clear, the vehicle reports
  the gap in its --stats events, runs all its steps and both processes exit 0.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_bus_rig import TRANSPORT, Pair, needs_bus, rig, rig_main, say_transport, short_scenario  # noqa: E402

from drivers.nodes import FAULT_TIMEOUT  # noqa: E402
from hil.config import load_controllers, load_thrusters  # noqa: E402

NAMES = ("PORT", "STBD", "VFWD", "VAFT")
#: real-time scheduling of the world's and vehicle's loops, as seen by a third listener: ~0.4 ms on an
#: idle machine, 27 ms once under a fresh-clone make test's load (bound 5 ms then); well under the
#: status period (0.1 s), so a watchdog one period late still fails the test
JITTER_S = 0.04


def rig_sigstop(params: dict, tmp: Path) -> dict:
    from drivers.bus import open_bus
    from drivers.can_codec import CanCodec, FrameError

    codec = CanCodec()
    scen = short_scenario("paper-5.1-square", tmp, params["duration_s"], name="sigstop-realtime")
    pair = Pair(scen, "yaw=afsm", "realtime", tmp)
    bus = open_bus(TRANSPORT, port=pair.port)
    log: list = []
    done = threading.Event()
    wanted = {codec.frame_id(f"THR_{k}_{n}"): f"THR_{k}_{n}" for k in ("SETPOINT", "STATUS") for n in NAMES}

    def listen():
        while not done.is_set():
            m = bus.recv(0.1)
            if m is not None and m.arbitration_id in wanted and not m.is_extended_id:
                try:
                    name, sig = codec.decode(m.arbitration_id, bytes(m.data))
                except FrameError:
                    continue
                log.append((time.monotonic(), name, sig))

    th = threading.Thread(target=listen, daemon=True)
    th.start()
    try:
        t_start = time.monotonic()
        # wait until the run is under way (setpoints flowing), then stop at stop_s
        while not any(n.startswith("THR_SETPOINT") for _, n, _ in log) and time.monotonic() - t_start < 20:
            time.sleep(0.05)
        time.sleep(params["stop_s"])
        t_stop = time.monotonic()
        pair.procs["vehicle"].send_signal(signal.SIGSTOP)
        time.sleep(params["stopped_s"])
        t_cont = time.monotonic()
        pair.procs["vehicle"].send_signal(signal.SIGCONT)
        rcs = pair.wait(params["duration_s"] + 30)
        done.set()
        th.join(2)
        return {
            "rc": rcs,
            "t_stop": t_stop,
            "t_cont": t_cont,
            "log": [(t, n, s) for t, n, s in log],
            "stats": {s: pair.stats(s) for s in pair.procs},
            "stderr": {s: pair.stderr(s) for s in pair.procs},
        }
    finally:
        done.set()
        bus.shutdown()
        pair.stop()


def rig_late_syncs(params: dict, tmp: Path) -> dict:
    """Short SIGSTOPs of the *world* (longer than the vehicle's 1.5-period timer, shorter than its
    stall threshold): each SYNC then comes after the vehicle ran that step on its timer.  A third
    listener records, for every THR_SETPOINT_PORT, its step minus the newest SYNC step."""
    from drivers.bus import open_bus
    from drivers.can_codec import CanCodec, FrameError

    codec = CanCodec()
    scen = short_scenario("paper-5.1-square", tmp, params["duration_s"], name="late-syncs-realtime")
    pair = Pair(scen, "yaw=afsm", "realtime", tmp)
    bus = open_bus(TRANSPORT, port=pair.port)
    lead: list = []
    done = threading.Event()
    sync_id, sp_id = codec.frame_id("SYNC"), codec.frame_id("THR_SETPOINT_PORT")

    def listen():
        sync = None
        while not done.is_set():
            m = bus.recv(0.1)
            if m is None or m.is_extended_id or m.arbitration_id not in (sync_id, sp_id):
                continue
            try:
                name, sig = codec.decode(m.arbitration_id, bytes(m.data))
            except FrameError:
                continue
            if name == "SYNC":
                sync = int(sig["step"]) & 0xFFFF
            elif sync is not None:
                lead.append((time.monotonic(), ((int(sig["step"]) - sync + 0x8000) & 0xFFFF) - 0x8000))

    th = threading.Thread(target=listen, daemon=True)
    th.start()
    try:
        t_start = time.monotonic()
        while not lead and time.monotonic() - t_start < 20:
            time.sleep(0.05)
        time.sleep(2.0)
        for _ in range(params["late"]):
            pair.procs["world"].send_signal(signal.SIGSTOP)
            time.sleep(params["stopped_s"])
            pair.procs["world"].send_signal(signal.SIGCONT)
            time.sleep(0.7)
        t_end = time.monotonic()
        rcs = pair.wait(params["duration_s"] + 30)
        done.set()
        th.join(2)
        return {
            "rc": rcs,
            "t_end": t_end,
            "lead": lead,
            "stderr": {s: pair.stderr(s) for s in pair.procs},
            "stats": {s: pair.stats(s) for s in pair.procs},
        }
    finally:
        done.set()
        bus.shutdown()
        pair.stop()


def rig_repeated_stops(params: dict, tmp: Path) -> dict:
    """SIGSTOPs of the *vehicle*, each longer than its stall threshold, each sent the moment a third
    listener hears the vehicle's first setpoint of a step: often while the vehicle still sends and
    records that step, outside its receive's wait, where a stall once went unseen."""
    from drivers.bus import open_bus
    from drivers.can_codec import CanCodec

    codec = CanCodec()
    scen = short_scenario("paper-5.1-square", tmp, params["duration_s"], name="repeated-stops-realtime")
    pair = Pair(scen, "yaw=pi", "realtime", tmp)
    bus = open_bus(TRANSPORT, port=pair.port)
    done, heard = threading.Event(), threading.Event()
    sp_id = codec.frame_id("THR_SETPOINT_PORT")

    def listen():
        while not done.is_set():
            m = bus.recv(0.1)
            if m is not None and m.arbitration_id == sp_id and not m.is_extended_id:
                heard.set()

    th = threading.Thread(target=listen, daemon=True)
    th.start()
    vehicle = pair.procs["vehicle"]
    stops = 0
    try:
        heard.wait(20)
        time.sleep(1.0)
        for _ in range(params["stops"]):
            heard.clear()
            if not heard.wait(2.0):
                break
            vehicle.send_signal(signal.SIGSTOP)
            time.sleep(params["stopped_s"])
            vehicle.send_signal(signal.SIGCONT)
            stops += 1
            time.sleep(params["gap_s"])
        rcs = pair.wait(params["duration_s"] + 30)
        return {"rc": rcs, "stops": stops, "stats": {s: pair.stats(s) for s in pair.procs}}
    finally:
        done.set()
        th.join(2)
        bus.shutdown()
        pair.stop()


RIGS = {"sigstop": rig_sigstop, "late_syncs": rig_late_syncs, "repeated_stops": rig_repeated_stops}


_RUN: dict = {}


def sigstop_run() -> dict:
    if not _RUN:
        r = rig(__file__, "sigstop", {"duration_s": 24.0, "stop_s": 6.0, "stopped_s": 3.0}, timeout=120)
        assert r["rc"] == {"vehicle": 0, "world": 0}, r["stderr"]
        log, t_cont = r["log"], r["t_cont"]
        sp_times = [t for t, n, _ in log if n.startswith("THR_SETPOINT")]
        last_sp = max(t for t in sp_times if t < t_cont)
        zero_after, spun_down_after, holds = {}, {}, {}
        for n in NAMES:
            st = [(t, s) for t, name, s in log if name == f"THR_STATUS_{n}" and last_sp < t < t_cont]
            z = next(t for t, s in st if s["prop_speed_setpoint_rad_s"] == 0.0 and int(s["fault_bits"]) & FAULT_TIMEOUT)
            zero_after[n] = z - last_sp
            holds[n] = all(s["prop_speed_setpoint_rad_s"] == 0.0 for t, s in st if t >= z)
            slow = next((t for t, s in st if t >= z and abs(s["prop_speed_rad_s"]) <= 1.0), None)
            spun_down_after[n] = None if slow is None else slow - last_sp
        r.update(
            sp_times=sp_times, last_sp=last_sp, zero_after=zero_after, spun_down_after=spun_down_after, holds=holds
        )
        print(
            json.dumps(
                {
                    "zero_setpoint_after_last_setpoint_s": zero_after,
                    "prop_below_1_rad_s_after_s": spun_down_after,
                    "vehicle_events": r["stats"]["vehicle"]["events"],
                },
                indent=1,
            )
        )
        _RUN.update(r)
    return _RUN


@pytest.mark.hil
@needs_bus
def test_sigstop_thrusters_zero_after_timeout(record_property):
    """Each node zeroes (and keeps zero) well within setpoint_timeout_s + 2 control periods as seen
    on the bus (the tight bound is the next test). Then the propeller spins down."""
    say_transport(record_property, "SIGSTOP vehicle 3 s, realtime")
    period = 0.1
    timeout_s = load_thrusters().model.setpoint_timeout_s
    r = sigstop_run()
    assert r["last_sp"] <= r["t_stop"] + 0.05, "no setpoint while the vehicle is stopped"
    record_property("zero_setpoint_after_last_setpoint_s", json.dumps(r["zero_after"]))
    record_property("prop_speed_below_1rad_s_after_s", json.dumps(r["spun_down_after"]))
    assert all(r["holds"].values()), r["holds"]
    assert max(r["zero_after"].values()) <= timeout_s + 2 * period + 0.05, r["zero_after"]
    for n in NAMES:
        assert r["spun_down_after"][n] is not None and r["spun_down_after"][n] - r["zero_after"][n] < 1.0


@pytest.mark.hil
@needs_bus
def test_sigstop_thrusters_zero_within_timeout(record_property):
    """The watchdog is checked at the plant's 10 ms sub-steps (hil/world.py): the speed command is
    zero from the first sub-step past setpoint_timeout_s after the last setpoint, and the status
    frame of that period (the next one on the bus, at most 100 ms later) reports it. In real time the
    world sends each period's frames when its wall-clock period is due, so the bus adds the loops'
    scheduling jitter (JITTER_S; measured here idle: 0.4004 s for all four)."""
    say_transport(record_property)
    r = sigstop_run()
    assert max(r["zero_after"].values()) <= load_thrusters().model.setpoint_timeout_s + 0.1 + JITTER_S, r["zero_after"]


@pytest.mark.hil
@needs_bus
def test_sigstop_vehicle_notices_gap_and_resumes(record_property):
    say_transport(record_property)
    r = sigstop_run()
    assert any(t > r["t_cont"] for t in r["sp_times"]), "setpoints again after SIGCONT"
    for n in NAMES:
        later = [(t, s) for t, name, s in r["log"] if name == f"THR_STATUS_{n}" and t > r["t_cont"] + 1.0]
        assert later and not int(later[-1][1]["fault_bits"]) & FAULT_TIMEOUT
    ev = r["stats"]["vehicle"]["events"]
    record_property("vehicle_events", json.dumps(ev))
    assert any("stalled" in e for e in ev), ev
    assert r["stats"]["vehicle"]["steps"] == 240
    # run --json's `timing` (docs/can.md) counts what the events say: one stall at least
    assert r["stats"]["vehicle"]["timing"]["stalls"] == sum("stalled" in e for e in ev) >= 1


@pytest.mark.hil
@needs_bus
def test_vehicle_stays_on_the_worlds_step_when_syncs_come_late(record_property):
    """A slow world (a loaded machine) sends a SYNC after the vehicle ran that step on its timer: the
    vehicle must not run it again (it did, one step ahead of the world for good at each late SYNC,
    and after three the delayed-data check marked every sensor `fault`: issue 9)."""
    say_transport(record_property)
    r = rig(__file__, "late_syncs", {"duration_s": 14.0, "late": 6, "stopped_s": 0.25}, timeout=120)
    assert r["rc"] == {"vehicle": 0, "world": 0}, r["stderr"]
    start = sorted(d for t, d in r["lead"][:40])[20]
    after = sorted(d for t, d in r["lead"] if t > r["t_end"] + 0.5)
    record_property("setpoint_step_minus_sync_step", json.dumps({"start": start, "end": sorted(set(after))}))
    print("setpoint step - SYNC step: start", start, "end", sorted(set(after)))
    assert after, "setpoints after the late SYNCs"
    timing = r["stats"]["vehicle"]["timing"]
    record_property("timing", json.dumps(timing))
    assert timing["late_syncs"] >= 1 and timing["timer_steps"] >= timing["late_syncs"], timing
    # the same lead as at the start (a timer step before a late SYNC leads by one for a moment: median)
    assert after[len(after) // 2] == start, (start, sorted(set(after)))


@pytest.mark.hil
@needs_bus
def test_every_stop_of_the_vehicle_past_the_stall_threshold_is_a_stall_and_a_resync(record_property):
    """Each stop (0.7 s, past the loop's 0.5 s threshold) is sent the moment the vehicle's first
    setpoint of a step is heard, so that it often lands while the vehicle still sends and records
    that step, outside its receive; every stop must be seen (stale frames dropped, a resync to the
    world's step), not run off as a burst of the queued steps on stale data (before the fix: 6 and
    7 of 8 seen in two of three runs)."""
    say_transport(record_property, "8 SIGSTOPs of the vehicle mid-step, realtime")
    duration_s = 17.0  # the eight stops end ~12 s into the run, more on a loaded machine
    params = {"duration_s": duration_s, "stops": 8, "stopped_s": 0.7, "gap_s": 0.6}
    r = rig(__file__, "repeated_stops", params, timeout=120)
    assert r["rc"] == {"vehicle": 0, "world": 0}, r["stats"]
    timing = r["stats"]["vehicle"]["timing"]
    record_property("timing", json.dumps(timing))
    assert r["stops"] == 8, r
    assert timing["stalls"] >= 8 and timing["resyncs"] >= 8, (timing, r["stats"]["vehicle"]["events"])
    steps = round(duration_s / load_controllers().control_period_s)
    assert r["stats"]["vehicle"]["steps"] == steps  # every step of the run, the resynced ones recorded


if __name__ == "__main__":
    rig_main(RIGS)
