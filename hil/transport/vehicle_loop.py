"""The vehicle process's loop: it knows only what arrives on CAN (never imports the plant).

Lockstep: a step's inputs are complete when SYNC(k) and the frames_in_step frames it announces
have arrived (in any order); then the controller runs and the four setpoints go out, stamped k.
Real time: the same trigger, plus the vehicle's own timer: if a period passes without complete
inputs it runs on the latest data (stale/lost bookkeeping then decides the safe action). A loop
that did not run for > max(0.5 s, 5 periods) (SIGSTOP, starved) reports it, drops the stale
frames queued meanwhile and resynchronises to the next SYNC; steps it never computed are recorded
with zero setpoints (what the thruster watchdogs did) and reported.
Every one of these decisions, and the clock values the software read, go to ``input_record``
(hil.transport.input_record.InputRecorder) when given: replay drives the software from them.
The receive path is watched: silence for `silent_s` or a python-can receive error is counted,
reported and the bus handle reopened.
"""

from __future__ import annotations

import dataclasses
import select
import time

from drivers.bus import BusHandle, BusReceiveError
from hil.record import RunRecord
from hil.transport.frames import FramePort
from hil.vehicle_inputs import VehicleInputs

SETPOINTS = ("THR_SETPOINT_PORT", "THR_SETPOINT_STBD", "THR_SETPOINT_VFWD", "THR_SETPOINT_VAFT")


def _drain(port: FramePort, budget_s: float = 0.5) -> int:
    """Read and discard whatever is queued on the bus handle now; returns how many frames."""
    try:
        fd = port.handle.bus.fileno()
    except (AttributeError, NotImplementedError):
        fd = -1
    n, t_end = 0, time.monotonic() + budget_s
    while time.monotonic() < t_end:
        if fd >= 0 and not select.select([fd], [], [], 0)[0]:
            break
        try:
            if port.recv(0) is None and fd < 0:
                break
        except BusReceiveError:
            break
        n += 1
    return n


def already_run(sync_k: int, k: int) -> bool:
    """Is SYNC step ``sync_k`` one this loop, now at step ``k`` (the next it will run), has run?"""
    return 0 < ((k - sync_k) & 0xFFFF) < 0x8000


def run_vehicle(
    bench,
    port: FramePort,
    clock: str,
    n_steps: int,
    silent_s: float = 1.0,
    stop=lambda: False,
    on_step=None,
    link=None,
    input_record=None,
):
    """Returns (RunRecord with the control half, stats).  ``link`` (hil.vehicle_link.VehicleLink)
    applies commands between steps under ``link.lock``; ``input_record``: an InputRecorder."""
    codec = port.codec
    period = bench.ctrl.control_period_s
    inputs = VehicleInputs()
    vehicle = None
    record: RunRecord = bench.make_record()
    k = 0
    need: int | None = None
    count = 0
    complete_at = 0.0
    latencies_ms: list[float] = []
    events: list[str] = []
    # what made this run differ from lockstep (real time only): steps run on the timer before all
    # their frames came, SYNCs for a step already run, jumps to a SYNC ahead, stalls of this process
    timing = {"timer_steps": 0, "late_syncs": 0, "resyncs": 0, "stalls": 0}
    last_rx = time.monotonic()
    last_step_wall = time.monotonic()
    last_hb = 0.0
    started = False
    t0 = time.monotonic()
    last_cs = None
    from hil.kernel import warm_up

    # Always, not only when a DOF starts on AFSM: the operator may switch to it at any step, and a
    # kernel loaded at that step stalls the loop (0.2-0.8 s: missed steps, a telemetry gap). Before
    # the boot-up heartbeat, so it loads while the world starts.
    warm_s = warm_up("afsm")
    # the bus was not read while the kernel loaded (seconds when it compiles: an empty cache after
    # an edit): that is not a silent bus, so the silence clock starts now (it reopened at step 0)
    last_rx = last_step_wall = time.monotonic()
    # when this loop last ran: the end of its last receive, or of its own slow work (a drain, a
    # reopen). A stall is measured from it, so a stop anywhere in the loop shows, not only one
    # inside the receive's wait (a SIGSTOP while it stepped or sent once went unseen: the loop
    # then ran the queued stale steps in a burst, a loaded make test found)
    ran = last_rx
    clk = (lambda: k * period) if clock == "lockstep" else (lambda: time.monotonic() - t0)
    rec = input_record
    if rec is not None and link is not None:
        link.record_applied()  # from now on the link keeps what it applies for the step records
    while k < n_steps and not stop():
        now = time.monotonic()
        if not started and now - last_hb > 0.05:  # boot-up heartbeat until the first SYNC
            port.send("HEARTBEAT_VEHICLE", {"state": 5.0})
            last_hb = now
        wait = 0.05 if not started else (period if clock == "lockstep" else 0.005)
        try:
            r = port.recv(wait)
        except BusReceiveError as err:
            events.append(f"receive error: {err}")
            ran = time.monotonic()  # the handle has been reopened: time the loop spent itself
            continue
        now = time.monotonic()
        stalled = now - ran - wait
        ran = now
        if started and stalled > max(0.5, 5 * period) and clock == "lockstep":
            events.append(f"vehicle loop stalled for {stalled:.1f} s at step {k} (lockstep: the world waited)")
        elif started and stalled > max(0.5, 5 * period):
            # this process did not run (SIGSTOP, starved): what queued meanwhile is stale; drop it
            # (bad frames among it are still counted) and act on the next SYNC
            timing["stalls"] += 1
            if rec is not None:
                rec.stall(k)
            dropped = _drain(port)
            if rec is not None:
                rec.drain_end(k, dropped)
            events.append(
                f"vehicle loop stalled for {stalled:.1f} s at step {k} (process stopped or starved): "
                f"dropped {dropped} stale frames, resynchronising to the next SYNC"
            )
            need, count = None, 0
            last_rx = last_step_wall = ran = time.monotonic()
            continue
        if r is None:
            if now - last_rx > silent_s:
                events.append(f"bus silent for {now - last_rx:.1f} s at step {k}: reopening the bus handle")
                port.handle.reopen()
                last_rx = now
                ran = time.monotonic()
            timer_due = clock == "realtime" and started and now - last_step_wall > 1.5 * period
            if not timer_due:
                continue
        else:
            last_rx = now
            name, sig, _ts = r
            if name == "SYNC":
                started = True
                need = int(sig["frames_in_step"])
                sync_k = int(sig["step"])
                if clock == "realtime" and already_run(sync_k, k):
                    # a late SYNC (a slow world) for a step this loop already ran on its timer, on the
                    # data it had: take its frames, do not run that step again.  Running it again put the
                    # vehicle one step ahead of the world at every late SYNC, for good, until the
                    # delayed-data check marked every sensor `fault` (issue 9, a loaded machine).
                    need, count = None, 0
                    timing["late_syncs"] += 1
                    if rec is not None:
                        rec.late_sync(k)
                if clock == "realtime" and sync_k > k and last_cs is not None:
                    # the world is ahead (stall, lost frames): the steps in between had no control
                    for j in range(k, min(sync_k, n_steps)):
                        record.add_control(dataclasses.replace(last_cs, t_s=j * period, setpoints_N=(0.0,) * 4))
                    events.append(
                        f"resynchronised from step {k} to SYNC step {sync_k}: {sync_k - k} steps without control"
                    )
                    timing["resyncs"] += 1
                    if rec is not None:
                        rec.resync(k, min(sync_k, n_steps))
                    k = min(sync_k, n_steps)
                    if k >= n_steps:
                        break
            elif name.startswith("THR_SETPOINT"):
                continue
            else:
                t_in = clk()
                inputs.ingest(name, sig, t_in)
                if rec is not None:
                    rec.clocks.append(t_in)
                count += 1
            if need is None or count < need:
                if not (clock == "realtime" and started and now - last_step_wall > 1.5 * period):
                    continue
            complete_at = time.perf_counter()
        if vehicle is None:
            vehicle = bench.make_vehicle(inputs, codec)
            if link is not None:
                link.attach(vehicle)
        applied = ()
        if link is not None:
            with link.lock:
                applied = link.take_applied()
                health_now_s = clk()
                out = vehicle.step(k * period, health_now_s=health_now_s)
        else:
            health_now_s = clk()
            out = vehicle.step(k * period, health_now_s=health_now_s)
        on_timer = need is None or count < need
        timing["timer_steps"] += on_timer
        if rec is not None:
            rec.step(k, on_timer, health_now_s, applied)
        for i, m in enumerate(SETPOINTS):
            port.send(m, {"thrust_setpoint_N": out.setpoints_N[i], "step": k & 0xFFFF})
        port.send("HEARTBEAT_VEHICLE", {"state": 5.0})
        latencies_ms.append((time.perf_counter() - complete_at) * 1e3)
        record.add_control(out.step)
        last_cs = out.step
        if on_step is not None:
            on_step(k, out)
        if link is not None:
            link.on_step(k, out, n_steps, k * period)
        k += 1
        need, count = None, 0
        last_step_wall = time.monotonic()
    return record, {
        "sent": port.sent,
        "received": port.received,
        "bad_frames": port.bad.as_dict(),
        # the bus handle's own counters (own-id frames dropped before decoding, receive errors, reopens)
        "bus_handle": port.handle.stats() if isinstance(port.handle, BusHandle) else {},
        "latency_ms": latencies_ms,
        "events": events,
        "timing": timing,
        "steps": k,
        "kernel_warm_up_s": warm_s,
    }
