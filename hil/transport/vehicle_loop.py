"""The vehicle process's loop: it knows only what arrives on CAN (never imports the plant).

Lockstep: a step's inputs are complete when SYNC(k) and the frames_in_step frames it announces
have arrived (in any order); then the controller runs and the four setpoints go out, stamped k.
Real time: the same trigger, plus the vehicle's own timer: if a period passes without complete
inputs it runs on the latest data (stale/lost bookkeeping then decides the safe action).
The receive path is watched: silence for `silent_s` or a python-can receive error is counted,
reported and the bus handle reopened.
"""
from __future__ import annotations

import time

from drivers.bus import BusReceiveError
from hil.record import RunRecord
from hil.transport.frames import FramePort
from hil.vehicle_inputs import VehicleInputs

SETPOINTS = ("THR_SETPOINT_PORT", "THR_SETPOINT_STBD", "THR_SETPOINT_VFWD", "THR_SETPOINT_VAFT")


def run_vehicle(bench, port: FramePort, clock: str, n_steps: int, silent_s: float = 1.0, stop=lambda: False,
                on_step=None, link=None):
    """Returns (RunRecord with the control half, stats)."""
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
    last_rx = time.monotonic()
    last_step_wall = time.monotonic()
    last_hb = 0.0
    started = False
    t0 = time.monotonic()
    clk = (lambda: k * period) if clock == "lockstep" else (lambda: time.monotonic() - t0)
    while k < n_steps and not stop():
        now = time.monotonic()
        if not started and now - last_hb > 0.05:          # boot-up heartbeat until the first SYNC
            port.send("HEARTBEAT_VEHICLE", {"state": 5.0})
            last_hb = now
        try:
            r = port.recv(0.05 if not started else (period if clock == "lockstep" else 0.005))
        except BusReceiveError as err:
            events.append(f"receive error: {err}")
            continue
        now = time.monotonic()
        if r is None:
            if now - last_rx > silent_s:
                events.append(f"bus silent for {now - last_rx:.1f} s at step {k}: reopening the bus handle")
                port.handle.reopen()
                last_rx = now
            timer_due = clock == "realtime" and started and now - last_step_wall > 1.5 * period
            if not timer_due:
                continue
        else:
            last_rx = now
            name, sig, _ts = r
            if name == "SYNC":
                started = True
                need = int(sig["frames_in_step"])
            elif name.startswith("THR_SETPOINT"):
                continue
            else:
                inputs.ingest(name, sig, clk())
                count += 1
            if need is None or count < need:
                if not (clock == "realtime" and started and now - last_step_wall > 1.5 * period):
                    continue
            complete_at = time.perf_counter()
        if vehicle is None:
            vehicle = bench.make_vehicle(inputs, codec)
            if link is not None:
                link.attach(vehicle)
        if link is not None:
            with link.lock:
                out = vehicle.step(k * period, health_now_s=clk())
        else:
            out = vehicle.step(k * period, health_now_s=clk())
        for i, m in enumerate(SETPOINTS):
            port.send(m, {"thrust_setpoint_N": out.setpoints_N[i], "step": k & 0xFFFF})
        port.send("HEARTBEAT_VEHICLE", {"state": 5.0})
        latencies_ms.append((time.perf_counter() - complete_at) * 1e3)
        record.add_control(out.step)
        if on_step is not None:
            on_step(k, out)
        if link is not None:
            link.on_step(k, out, n_steps, k * period)
        k += 1
        need, count = None, 0
        last_step_wall = time.monotonic()
    return record, {"sent": port.sent, "received": port.received, "bad_frames": port.bad.as_dict(),
                    "latency_ms": latencies_ms, "events": events, "steps": k}
