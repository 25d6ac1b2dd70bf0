"""The world process's loop (plant + all emulated nodes) on a CAN bus, lockstep or real time."""

from __future__ import annotations

import time

from hil.errors import LockstepTimeout
from hil.kernel import warm_up
from hil.runner import SETPOINT_MESSAGES, Bench
from hil.transport.frames import FramePort

SP_INDEX = {m: i for i, m in enumerate(SETPOINT_MESSAGES)}


def wait_for_vehicle(port: FramePort, timeout_s: float, stop=lambda: False) -> bool:
    """CANopen boot-up: wait for the vehicle's heartbeat before the first SYNC (False: asked to stop)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if stop():  # SIGINT/SIGTERM during start-up: end cleanly
            return False
        got = port.recv_or_report(0.05)
        if got and got[0] == "HEARTBEAT_VEHICLE":
            return True
    raise LockstepTimeout(f"no HEARTBEAT_VEHICLE within {timeout_s:.1f} s: is `snorkel-hil vehicle` on this bus?")


def run_world(
    bench: Bench,
    port: FramePort,
    clock: str,
    timeout_s: float = 5.0,
    stop=lambda: False,
    on_truth=None,
    on_world=None,
    externals=None,
):
    """Run the scenario; returns (RunRecord with the truth half, stats dict). ``on_truth(sample)``
    gets the TruthSample of every control instant (hil.run_log.TruthLink publishes it);
    ``on_world(world)`` gets the World once, before the first step (operator faults: WorldFaultLink)."""
    codec = port.codec
    world = bench.make_world(codec)
    if on_world is not None:
        on_world(world)
    if externals is not None:  # sensor boards in processes of their own (external_nodes.py)
        externals.attach(world, max(timeout_s, 10.0))
    record = bench.make_record()
    period = bench.ctrl.control_period_s
    period_ms = int(round(period * 1000))
    warm_s = warm_up("plant")  # the kernels load while the vehicle starts, not in step 0
    if not wait_for_vehicle(port, max(timeout_s, 10.0), stop):
        return record, {
            "sent": port.sent,
            "received": port.received,
            "bad_frames": port.bad.as_dict(),
            "stopped_at_step": 0,
            "kernel_warm_up_s": warm_s,
        }
    frames = world.start()
    t_start = time.monotonic()
    first_sync_unix_s = time.time()  # wall clock: the parent compares it with its own (perf)
    for k in range(bench.n_steps):
        if stop():
            break
        for name, sig in frames:
            port.send(name, sig)
        n_ext = externals.exchange(k, world) if externals is not None else 0  # their frames are sent now
        port.send("SYNC", {"step": k, "frames_in_step": len(frames) + n_ext, "period_ms": period_ms})
        truth = world.truth()
        record.add_truth(truth)
        if on_truth is not None:
            on_truth(truth)
        if clock == "lockstep":
            got: dict[int, float] = {}
            deadline = time.monotonic() + timeout_s
            while len(got) < 4:
                if stop():  # SIGINT/SIGTERM: end cleanly, not as a timeout
                    return record, {
                        "sent": port.sent,
                        "received": port.received,
                        "bad_frames": port.bad.as_dict(),
                        "stopped_at_step": k,
                    }
                left = min(deadline - time.monotonic(), 0.1)
                if deadline - time.monotonic() <= 0:
                    raise LockstepTimeout(
                        f"lockstep: step {k}: {len(got)} of 4 thruster setpoints arrived within "
                        f"{timeout_s:.1f} s (vehicle process stopped or bus lost)"
                    )
                r = port.recv_or_report(left)
                if r and r[0] in SP_INDEX and int(r[1]["step"]) == (k & 0xFFFF):
                    got[SP_INDEX[r[0]]] = r[1]["thrust_setpoint_N"]
            world.apply_setpoints(got, k * period)
        else:
            # real time: apply whatever setpoints arrive until the next period is due
            due = t_start + (k + 1) * period
            while True:
                left = due - time.monotonic()
                if left <= 0:
                    break
                r = port.recv_or_report(left)
                if r and r[0] in SP_INDEX:
                    world.apply_setpoints({SP_INDEX[r[0]]: r[1]["thrust_setpoint_N"]}, world.t_s)
        frames = world.advance()
    return record, {
        "sent": port.sent,
        "received": port.received,
        "bad_frames": port.bad.as_dict(),
        "events": port.events,
        "first_sync_unix_s": first_sync_unix_s,
        "end_unix_s": time.time(),
        "kernel_warm_up_s": warm_s,
    }
