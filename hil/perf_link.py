"""`snorkel-hil perf --suite link`: vehicle-to-station telemetry over a clean tether (issue 4).

The vehicle's real link end (hil.vehicle_link.VehicleLink, driven by a real VehicleSoftware at
50 Hz) publishes through a `snorkel-hil tether` process to a station session; the latency of a
Control sample is its receive time minus its stamp (one clock: same machine). The baseline, in the
same run: a direct Zenoh pub/sub of the same serialized Control payload between two sessions
joined without the tether, at the same rate. Then the vehicle publishes as fast as it can step for
a few seconds: telemetry_msgs_per_s is what the station received per second (all kinds).
Well under 60 s in all.
"""

from __future__ import annotations

import subprocess
import threading
import time

import numpy as np

RATE_HZ = 50.0
LATENCY_S = 6.0
BURST_S = 3.0


def _pace(n: int, period: float, fn) -> None:
    t0 = time.perf_counter()
    for i in range(n):
        fn(i)
        delay = t0 + (i + 1) * period - time.perf_counter()
        if delay > 0:
            time.sleep(delay)


def run() -> dict:
    from drivers.can_codec import CanCodec
    from drivers.link.config import LinkConfig, open_session
    from drivers.link.loopback import free_port, unique_vehicle_id
    from drivers.link.presence import PresenceWatcher
    from drivers.link.telemetry import TelemetrySubscriber
    from drivers.proto import Control
    from hil.runner import Bench
    from hil.transport.bus_run import snorkel_command
    from hil.vehicle_inputs import VehicleInputs
    from hil.vehicle_link import VehicleLink, bench_config

    bench = Bench.load("sine-yaw-demo", "yaw=afsm")
    period = bench.ctrl.control_period_s
    vid = unique_vehicle_id("perf")
    veh_ep, tether_ep = f"tcp/127.0.0.1:{free_port()}", f"tcp/127.0.0.1:{free_port()}"
    tether = subprocess.Popen(
        snorkel_command() + ["tether", "--listen", tether_ep, "--forward", veh_ep],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    # telemetry at the control rate: telemetry_hz * period = 1 -> every step publishes
    link = VehicleLink(
        vid, veh_ep, False, 1.0 / period, period, scenario=bench.scenario.name, config=bench_config(bench)
    )
    vehicle = bench.make_vehicle(VehicleInputs(), CanCodec())
    link.attach(vehicle)
    out: dict = {}
    closers = [link.close]
    try:
        station = open_session(LinkConfig("station", vid, connect=(tether_ep,)))
        closers.append(station.close)
        seen = PresenceWatcher(station, vid, "vehicle")
        closers.append(seen.close)
        if not seen.wait(True, 10):
            raise RuntimeError("perf link: the station never saw the vehicle through the tether")
        lat: list[float] = []
        counts = {"n": 0}
        lock = threading.Lock()

        def on_ctl(m) -> None:
            with lock:
                lat.append((time.time_ns() - m.stamp_ns) / 1e6)

        def on_any(_m) -> None:
            with lock:
                counts["n"] += 1

        subs = [TelemetrySubscriber(station, vid, "control", on_ctl)]
        subs += [
            TelemetrySubscriber(station, vid, k, on_any) for k in ("control", "state", "thrusters", "nodes", "mode")
        ]
        closers += [s.close for s in subs]
        state = {"k": 0}

        def step(_i: int) -> None:
            k = state["k"]
            with link.lock:
                o = vehicle.step(k * period)
            link.on_step(k, o, 10**9, k * period)
            state["k"] = k + 1

        time.sleep(0.3)
        _pace(20, 1 / RATE_HZ, step)  # warm-up
        time.sleep(0.3)
        with lock:
            lat.clear()
        n_lat = int(LATENCY_S * RATE_HZ)
        _pace(n_lat, 1 / RATE_HZ, step)
        time.sleep(0.3)
        with lock:
            tl = np.array(lat)
        out["telemetry_latency_ms_p50"] = float(np.percentile(tl, 50))
        out["telemetry_latency_ms_p99"] = float(np.percentile(tl, 99))
        out["telemetry_latency_samples"] = int(len(tl))
        out["telemetry_latency_lost"] = int(n_lat - len(tl))

        # burst: step and publish as fast as possible
        with lock:
            counts["n"] = 0
        t0, k0 = time.perf_counter(), state["k"]
        while time.perf_counter() - t0 < BURST_S:
            step(0)
        sent_steps = state["k"] - k0
        wall = time.perf_counter() - t0
        time.sleep(0.5)
        with lock:
            got = counts["n"]
        out["telemetry_msgs_per_s"] = got / wall
        out["telemetry_burst_steps_per_s"] = sent_steps / wall
        out["telemetry_burst_delivered_fraction"] = got / max(1, 5 * sent_steps)

        # baseline: the same payload, direct Zenoh pub/sub, no tether, same rate
        payload = Control()
        payload.CopyFrom(link._last["control"])
        b_ep = f"tcp/127.0.0.1:{free_port()}"
        a = open_session(LinkConfig("vehicle", vid + "b", listen=(b_ep,)))
        closers.append(a.close)
        b = open_session(LinkConfig("station", vid + "b", connect=(b_ep,)))
        closers.append(b.close)
        blat: list[float] = []
        key = f"snorkel/{vid}b/control"

        def on_b(sample) -> None:
            m = Control.FromString(sample.payload.to_bytes())
            with lock:
                blat.append((time.time_ns() - m.stamp_ns) / 1e6)

        sub = b.declare_subscriber(key, on_b)
        closers.append(sub.undeclare)
        pub = a.declare_publisher(key)
        closers.append(pub.undeclare)
        matched = threading.Event()
        listener = pub.declare_matching_listener(lambda status: matched.set() if status.matching else None)
        closers.append(listener.undeclare)
        if not pub.matching_status.matching:
            matched.wait(5)

        def put(_i: int) -> None:
            payload.stamp_ns = time.time_ns()
            pub.put(payload.SerializeToString())

        _pace(20, 1 / RATE_HZ, put)
        time.sleep(0.3)
        with lock:
            blat.clear()
        _pace(n_lat, 1 / RATE_HZ, put)
        time.sleep(0.3)
        with lock:
            bl = np.array(blat)
        out["zenoh_baseline_latency_ms_p50"] = float(np.percentile(bl, 50))
        out["zenoh_baseline_latency_ms_p99"] = float(np.percentile(bl, 99))
        out["telemetry_payload_bytes"] = len(payload.SerializeToString())
    finally:
        for c in reversed(closers):
            try:
                c()
            except Exception:  # noqa: BLE001 - closing on the way out
                pass
        tether.terminate()
        try:
            tether.wait(5)
        except subprocess.TimeoutExpired:
            tether.kill()
    return out
