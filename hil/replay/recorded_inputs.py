"""Replay from the vehicle's own input record (issue 12, docs/replay.md "Real-time logs").

A run log's ``vehicle_input`` channel (hil.transport.input_record) says, numbered in one sequence
with the CAN frames, what the recorded vehicle loop did: which frames it ingested before each
control step and at which clock, the health clock of each step, whether the step ran on a complete
SYNC or on its timer, the stalls (and the frames they dropped), resyncs and late SYNCs, and every
command, mode change and failsafe the link applied before each step.  :func:`run_from_inputs`
drives the same ``VehicleSoftware`` from that record instead of from the SYNC trigger: every rx
frame goes through the same ``FramePort`` (strict decoding, bad frames counted as the vehicle
counted them), each frame the vehicle ingested is ingested at its recorded clock, each step runs at
its recorded health clock after its recorded changes.  So a real-time log replays exactly, wall
clock included.  A record that does not fit the frames (more frames than clocks, a step out of
order) raises :class:`InputRecordError` with where; the engine reports it, not exact.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from drivers.proto import VehicleInput
from hil import operator
from hil.transport.frames import FramePort
from hil.transport.vehicle_loop import SETPOINTS
from hil.vehicle_inputs import VehicleInputs

K = VehicleInput.Kind
STEPS = (K.STEP_SYNC, K.STEP_TIMER)
RESYNC = K.RESYNC


class InputRecordError(Exception):
    """The input record does not fit the recorded frames (the message says where)."""


def apply_recorded(vehicle: Any, a: Any) -> None:
    """One recorded change (snorkel.AppliedInput): a command through the function the link uses,
    or a mode the vehicle set itself (attach, failsafe)."""
    if a.HasField("command"):
        operator.apply_command(vehicle, a.command)
        return
    if a.failsafe_action:
        vehicle.failsafe_action = a.failsafe_action
    vehicle.set_mode(a.mode, a.reason)


def run_from_inputs(
    bench: Any, port: FramePort, frames: list[Any], records: list[tuple[int, Any]], n_steps: int, watch: Any
) -> tuple[Any, dict[str, Any]]:
    """Run the vehicle software on ``frames`` (RecordedFrame, in sequence order; ``port`` reads the
    same rx frames in the same order) as ``records`` ((sequence, VehicleInput)) say the recorded loop
    did.  Returns (RunRecord with the control half, stats) like run_vehicle."""
    inputs = VehicleInputs()
    record = bench.make_record()
    rx_sequences = [f.sequence for f in frames if not f.tx]  # in order, as ``port`` hands them out
    stats: dict[str, Any] = dict.fromkeys(("steps", "sync_steps", "timer_steps", "stalls", "resyncs", "late_syncs"), 0)
    stats["applied"] = 0  # commands and mode changes applied
    port.send("HEARTBEAT_VEHICLE", {"state": 5.0})  # the boot heartbeat (compared, not counted)
    try:
        _drive(rx_sequences, records, port, bench, inputs, record, n_steps, watch, stats)
    except InputRecordError as err:
        stats["input_record_error"] = str(err)
    return record, stats


def _drive(rx_sequences, records, port, bench, inputs, record, n_steps, watch, stats) -> int:
    """The loop of :func:`run_from_inputs`; returns the steps run (raises InputRecordError)."""
    codec = port.codec
    period = bench.ctrl.control_period_s
    vehicle = None
    pending: list[tuple[str, dict[str, float]]] = []
    draining = False
    last_cs = None
    steps = 0
    n_rx, next_rx = len(rx_sequences), 0
    for seq, x in records:
        while next_rx < n_rx and rx_sequences[next_rx] < seq:  # the rx frames before this record, in order
            next_rx += 1
            r = port.recv(0)
            if r is None or draining:
                continue
            name = r[0]
            if name == "SYNC" or name.startswith("THR_SETPOINT"):
                continue
            pending.append((name, r[1]))
        clocks = x.ingest_clock_s
        extra = len(pending) - len(clocks)
        if extra != 0 and not (x.kind == K.STALL and extra == 1):
            raise InputRecordError(
                f"input record {seq} ({K.Name(x.kind)} at step {x.step}) holds {len(clocks)} ingest clocks "
                f"but {len(pending)} frames were ingested before it"
            )
        for (name, sig), t in zip(pending, clocks):
            inputs.ingest(name, sig, t)
        pending.clear()
        if x.kind in STEPS:
            k = x.step
            if k < steps:
                raise InputRecordError(f"input record {seq}: step {k} after step {steps - 1}")
            if vehicle is None:
                vehicle = bench.make_vehicle(inputs, codec)
                watch.attach(vehicle)
            for a in x.applied:
                apply_recorded(vehicle, a)
            stats["applied"] += len(x.applied)
            out = vehicle.step(k * period, health_now_s=x.health_now_s)
            for j, m in enumerate(SETPOINTS):
                port.send(m, {"thrust_setpoint_N": out.setpoints_N[j], "step": k & 0xFFFF})
            port.send("HEARTBEAT_VEHICLE", {"state": 5.0})
            record.add_control(out.step)
            last_cs = out.step
            watch.on_step(k, out, n_steps, k * period)
            stats["timer_steps" if x.kind == K.STEP_TIMER else "sync_steps"] += 1
            steps = stats["steps"] = k + 1
            if steps >= n_steps:
                break
        elif x.kind == K.RESYNC:
            if last_cs is not None:  # as the loop: the steps in between had no control
                for j in range(x.step, x.to_step):
                    record.add_control(dataclasses.replace(last_cs, t_s=j * period, setpoints_N=(0.0,) * 4))
            steps = stats["steps"] = max(steps, x.to_step)
            stats["resyncs"] += 1
            if steps >= n_steps:
                break
        elif x.kind == K.STALL:
            draining = True
            stats["stalls"] += 1
        elif x.kind == K.DRAIN_END:
            draining = False
        elif x.kind == K.LATE_SYNC:
            stats["late_syncs"] += 1
    return steps
