"""`snorkel-hil perf --suite can`: the CAN bus path, measured on this machine (issue 3).

- lockstep_realtime_factor: simulated s / wall s of the stepping of `snorkel-hil run paper-5.1-square
  --transport lockstep --json` (a subprocess), from the world's first SYNC to the end of its last step
  (target >= 100); lockstep_realtime_factor_baseline: the in-process run of the same scenario in this
  suite (hil.perf_core.realtime_factor); lockstep_start_s: start-up of both processes up to the first
  SYNC (target <= 0.6 s); lockstep_end_to_end_factor: simulated s / wall s of the whole command,
  namespace re-exec, start-up and shutdown included; lockstep_transport says which bus.
- bus_frames_per_s: frames per second one FramePort receives and decodes while another process
  sends through FramePort as fast as it can (encode -> python-can -> kernel -> python-can -> decode);
  bus_send_frames_per_s and bus_blast_lost (sent - received: kernel drops) alongside.
- vehicle_latency_ms_p50/_p99: real time, a 12 s copy of paper-5.1-square over the bus; per step,
  from the frame that completes the step's inputs to the last setpoint frame sent (the vehicle's
  --stats latency_ms; target p99 <= 5 ms).
- inproc_latency_ms_p50/_p99: the same work without a bus, from the same perf run: VehicleSoftware.step
  plus encoding the four setpoint frames, per step of the 160 s scenario in-process (the baseline).

udp buses are opened inside a private network namespace: the lockstep run re-executes itself, and
the bus measurements run in `python -m hil.perf_can --inner` under `unshare --net`.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SCENARIO = "paper-5.1-square"
CONTROLLER = "yaw=afsm"
REALTIME_S = 12.0
BLAST_S = 2.0


def _pct(xs, q) -> float:
    return float(np.percentile(np.asarray(xs, dtype=float), q)) if len(xs) else float("nan")


def _short_scenario(base: str, duration_s: float, directory: Path) -> Path:
    from hil.config import scenario_copy

    return scenario_copy(base, duration_s, directory, f"{base}-perf", min(2.0, duration_s / 4))


# --------------------------------------------------------------------------- in-process baseline
def inproc_latency(scenario: str = SCENARIO, controller: str = CONTROLLER) -> dict:
    """Per-step time of VehicleSoftware.step + encoding its four setpoint frames, no bus."""
    from drivers.can_codec import CanCodec
    from hil.runner import SETPOINT_MESSAGES, Bench
    from hil.vehicle_inputs import VehicleInputs

    bench = Bench.load(scenario, controller)
    codec = CanCodec()
    world = bench.make_world(codec)
    inputs = VehicleInputs()
    enc, dec = codec.encode, codec.decode
    fid = {m: codec.frame_id(m) for m in codec.message_names()}

    def deliver(frames, t_s):
        for name, sig in frames:
            n, s = dec(fid[name], enc(name, sig))
            inputs.ingest(n, s, t_s)

    deliver(world.start(), 0.0)
    vehicle = bench.make_vehicle(inputs, codec)
    period = bench.ctrl.control_period_s
    lat = []
    pc = time.perf_counter
    for k in range(bench.n_steps):
        t = k * period
        a = pc()
        out = vehicle.step(t)
        frames = [
            enc(m, {"thrust_setpoint_N": out.setpoints_N[i], "step": k & 0xFFFF})
            for i, m in enumerate(SETPOINT_MESSAGES)
        ]
        lat.append((pc() - a) * 1e3)
        world.apply_setpoints(
            {i: dec(fid[m], frames[i])[1]["thrust_setpoint_N"] for i, m in enumerate(SETPOINT_MESSAGES)}, t
        )
        deliver(world.advance(), t + period)
    return {"inproc_latency_ms_p50": _pct(lat, 50), "inproc_latency_ms_p99": _pct(lat, 99)}


# --------------------------------------------------------------------------- inside the namespace
def _blast(kind: str, port: int | None, seconds: float) -> None:
    """Sender: FramePort.send of DVL frames as fast as possible for `seconds`; prints the count."""
    from drivers.bus import BusHandle
    from drivers.can_codec import CanCodec
    from hil.transport.frames import FramePort

    codec = CanCodec()
    h = BusHandle(kind, None, port, own_ids=codec.frame_ids_sent_by("dvl"))
    fp = FramePort(h, codec)
    sig = {"surge_m_s": 0.1, "sway_m_s": -0.02, "heave_m_s": 0.0, "step": 0}
    n, t_end = 0, time.monotonic() + seconds
    try:
        while time.monotonic() < t_end:
            for _ in range(100):
                sig["step"] = n & 0xFFFF
                fp.send("DVL_VELOCITY", sig)
                n += 1
    finally:
        h.shutdown()
    print(n, flush=True)


def _bus_throughput(kind: str, seconds: float) -> dict:
    from drivers.bus import BusHandle, free_udp_port
    from drivers.can_codec import CanCodec
    from hil.transport.frames import FramePort

    codec = CanCodec()
    port = free_udp_port() if kind == "udp" else None
    rx = FramePort(BusHandle(kind, None, port, own_ids=codec.frame_ids_sent_by("vehicle")), codec)
    sender = subprocess.Popen(
        [sys.executable, "-c", f"from hil.perf_can import _blast; _blast({kind!r}, {port!r}, {seconds!r})"],
        stdout=subprocess.PIPE,
        text=True,
    )
    got, first, last = 0, None, None
    try:
        deadline = time.monotonic() + seconds + 10
        while time.monotonic() < deadline:
            r = rx.recv(0.5)
            if r is None:
                if sender.poll() is not None:
                    break
                continue
            last = time.perf_counter()
            first = first or last
            got += 1
        sent = int(sender.communicate(timeout=10)[0].strip() or 0)
    finally:
        if sender.poll() is None:
            sender.kill()
            sender.wait()
        rx.handle.shutdown()
    span = (last - first) if first and last and last > first else float("nan")
    return {
        "bus_frames_per_s": got / span if span == span else float("nan"),
        "bus_send_frames_per_s": sent / seconds,
        "bus_blast_sent": sent,
        "bus_blast_received": got,
        "bus_blast_lost": sent - got,
    }


def _realtime_latency(kind: str, duration_s: float) -> dict:
    from hil.runner import Bench
    from hil.transport.bus_run import run_over_bus

    with tempfile.TemporaryDirectory(prefix="snorkel-perf-") as d:
        path = _short_scenario(SCENARIO, duration_s, Path(d))
        bench = Bench.load(str(path), CONTROLLER)
        _record, info = run_over_bus(bench, "realtime", kind)
    lat = info["stats"]["vehicle"]["latency_ms"]
    return {
        "vehicle_latency_ms_p50": _pct(lat, 50),
        "vehicle_latency_ms_p99": _pct(lat, 99),
        "vehicle_latency_ms_max": float(max(lat)) if lat else float("nan"),
        "realtime_transport": info["transport"],
        "realtime_steps": len(lat),
        "realtime_bus_frames": info["bus_frames"],
    }


def _inner(params: dict) -> dict:
    from drivers.bus import resolve_kind

    kind = resolve_kind(params.get("bus", "auto"))
    out = _bus_throughput(kind, params["blast_s"])
    out.update(_realtime_latency(kind, params["realtime_s"]))
    return out


# --------------------------------------------------------------------------- outside
def _snorkel() -> list[str]:
    exe = Path(sys.executable).parent / "snorkel-hil"
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "drivers.cli"]


def lockstep_factor(scenario: str = SCENARIO, controller: str = CONTROLLER, bus: str = "auto") -> dict:
    t0 = time.perf_counter()
    p = subprocess.run(
        _snorkel() + ["run", scenario, "--controller", controller, "--transport", "lockstep", "--bus", bus, "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"perf can: lockstep run failed ({p.returncode}): {p.stderr.strip()[-500:]}")
    res = json.loads(p.stdout)
    ph = res["phases_s"]
    return {
        "lockstep_realtime_factor": res["sim_s"] / ph["steps_s"],
        "lockstep_start_s": ph["start_s"],
        "lockstep_end_to_end_factor": res["sim_s"] / wall,
        "lockstep_shutdown_s": ph["end_s"],
        "lockstep_transport": res["transport"],
        "lockstep_wall_s": wall,
        "lockstep_run_wall_s": res["wall_s"],
        "lockstep_sim_s": res["sim_s"],
        "lockstep_bus_frames": res["bus_frames"],
        "lockstep_bus_frames_per_s": res["bus_frames"] / ph["steps_s"],
    }


def run() -> dict:
    """All figures of the suite (perf stops it at its budget: no partial figures)."""
    from drivers import netns
    from drivers.bus import resolve_kind
    from hil.perf_core import realtime_factor

    t0 = time.perf_counter()
    out: dict = {}
    out.update(lockstep_factor())
    out["lockstep_realtime_factor_baseline"] = realtime_factor(repeats=2)[0]
    out.update(inproc_latency())
    kind = resolve_kind("auto")
    cmd = [
        sys.executable,
        "-m",
        "hil.perf_can",
        "--inner",
        json.dumps({"bus": kind, "realtime_s": REALTIME_S, "blast_s": BLAST_S}),
    ]
    if kind == "udp" and not netns.in_private_netns():
        cmd = netns.private_netns_command(cmd)
    p = subprocess.run(
        cmd,
        capture_output=True,
        text=True,
        timeout=120,
        env=dict(os.environ, **({netns.ENV_MARK: "1"} if kind == "udp" else {})),
    )
    if p.returncode != 0:
        raise RuntimeError(f"perf can: bus measurements failed ({p.returncode}): {p.stderr.strip()[-800:]}")
    out.update(json.loads(p.stdout.strip().splitlines()[-1]))
    out["can_wall_s"] = time.perf_counter() - t0
    return out


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--inner":
        print(json.dumps(_inner(json.loads(sys.argv[2]))))
    else:
        print(json.dumps(run(), indent=2))
