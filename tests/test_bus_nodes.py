"""`snorkel-hil node NAME`: a sensor board in a process of its own, over the bus.

- lockstep parity: `run --transport lockstep --external-nodes ...` (all four sensor boards, or the gyro
  in the fault scenario, where it has to play stuck/delay itself) gives the in-process metrics exactly;
- real time: the board runs as `snorkel-hil node gyro` (ps shows it), sends its own frames; kill -9 of
  that process -> the vehicle sees the gyro lost within lost_s (+ one period) and zeroes horizontal
  thrust, the world counts the missing DONEs and reports them, world and vehicle end normally;
- lockstep: a killed node fails the run with a message naming it (like a stopped vehicle).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_bus_rig import (  # noqa: E402
    ENV,
    ROOT,
    TRANSPORT,
    Pair,
    needs_bus,
    rig,
    rig_main,
    say_transport,
    short_scenario,
    snorkel,
    wait_for_frame,
)

from drivers.bus import free_udp_port  # noqa: E402
from hil.runner import run_scenario  # noqa: E402


def _node(name, scen, ctl, port, bench_port, tmp):
    return subprocess.Popen(
        snorkel()
        + ["node", name, scen, "--controller", ctl, "--bus", TRANSPORT]
        + (["--port", str(port)] if port else [])
        + ["--bench-port", str(bench_port), "--stats", str(tmp / f"node-{name}.json")],
        stdout=subprocess.DEVNULL,
        stderr=open(tmp / f"node-{name}.err", "w"),
        env=ENV,
    )


def rig_kill_node(params: dict, tmp: Path) -> dict:
    scen = short_scenario("paper-5.1-square", tmp, params["duration_s"], name="node-kill")
    port = free_udp_port() if TRANSPORT == "udp" else None
    bp = free_udp_port()
    node = _node("gyro", scen, "yaw=afsm", port, bp, tmp)
    pair = Pair(
        scen,
        "yaw=afsm",
        params["clock"],
        tmp,
        port=port,
        world_args=["--external-nodes", "gyro", "--bench-port", str(bp)],
        vehicle_args=["--health-json", str(tmp / "health.json")],
    )
    try:
        if "kill_after_sync_s" in params:
            # from the world's first SYNC on the bus, not from start-up, whose length is the machine's load
            from drivers.bus import open_bus
            from drivers.can_codec import CanCodec

            sync = CanCodec().frame_id("SYNC")
            bus = open_bus(TRANSPORT, port=pair.port)
            try:
                wait_for_frame(bus, {sync}, what="SYNC (the run never started)")
            finally:
                bus.shutdown()
            time.sleep(params["kill_after_sync_s"])
        else:
            time.sleep(params["kill_after_s"])
        cmdline = Path(f"/proc/{node.pid}/cmdline").read_bytes().split(b"\0")
        alive_before = node.poll() is None
        t_kill = time.monotonic()
        node.send_signal(signal.SIGKILL)
        node.wait(5)
        if params["clock"] == "lockstep":
            # the world fails the run; a lockstep vehicle waits for the next SYNC until it is stopped
            try:
                pair.procs["world"].wait(params["timeout_s"] + 10)
            except subprocess.TimeoutExpired:
                pass
            pair.procs["vehicle"].send_signal(signal.SIGTERM)
        rcs = pair.wait(params["duration_s"] + 30)
        out = {
            "rc": rcs,
            "node_rc": node.returncode,
            "alive_before": alive_before,
            "cmdline": [c.decode() for c in cmdline if c],
            "stats": {s: pair.stats(s) for s in pair.procs},
            "stderr": {s: pair.stderr(s) for s in pair.procs},
            "t_kill": t_kill,
        }
        if rcs.get("vehicle") == 0:
            out["health"] = json.loads((tmp / "health.json").read_text())
        return out
    finally:
        if node.poll() is None:
            node.kill()
            node.wait()
        pair.stop()


RIGS = {"kill_node": rig_kill_node}


@pytest.mark.hil
@needs_bus
@pytest.mark.parametrize(
    "name,nodes",
    [("paper-5.1-square", "gyro,hmr3000,pressure,dvl"), ("fault-signals", "gyro")],
    ids=[f"{TRANSPORT}-all-sensors", f"{TRANSPORT}-fault-signals-gyro"],
)
def test_external_nodes_lockstep_parity(name, nodes, record_property):
    say_transport(record_property, f"{name} --external-nodes {nodes}")
    ctl = "yaw=afsm"
    p = subprocess.run(
        snorkel()
        + [
            "run",
            name,
            "--controller",
            ctl,
            "--transport",
            "lockstep",
            "--bus",
            TRANSPORT,
            "--external-nodes",
            nodes,
            "--json",
        ],
        capture_output=True,
        text=True,
        env=ENV,
        cwd=ROOT,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr
    bus = json.loads(p.stdout)
    ref = run_scenario(name, ctl)
    record_property("lockstep_wall_s", bus["wall_s"])
    assert bus["transport"] == f"lockstep-{TRANSPORT}"
    assert bus["dofs"] == ref["dofs"], "same numbers, not close"


@pytest.mark.hil
@needs_bus
def test_killed_node_is_lost_in_realtime(record_property):
    say_transport(record_property, "kill -9 `snorkel-hil node gyro` 3.5 s after the first SYNC, realtime")
    # timed from the first SYNC: start-up (three processes, numba's kernels loaded by world and
    # vehicle) took from 1 to over 4.5 s with the machine's load, which a fixed 7 s could not absorb
    r = rig(__file__, "kill_node", {"clock": "realtime", "duration_s": 12.0, "kill_after_sync_s": 3.5}, timeout=90)
    assert r["alive_before"] and r["node_rc"] == -signal.SIGKILL
    i = r["cmdline"].index("node")  # ps shows `snorkel-hil node gyro ...`
    assert r["cmdline"][i + 1] == "gyro" and r["cmdline"][i - 1].endswith(("snorkel-hil", "drivers.cli")), r["cmdline"]
    assert r["rc"] == {"vehicle": 0, "world": 0}, r["stderr"]
    h = r["health"]
    assert len(h) == 120
    # the kill falls at ~3.5 s of scenario time (a real-time run: scenario time is wall time)
    ok_before = [x for x in h if x["t"] < 2.5]
    assert ok_before and all(x["states"]["gyro"] == "ok" for x in ok_before), "the external board was heard"
    lost = [x["t"] for x in h if x["states"]["gyro"] == "lost"]
    assert lost and all(x["states"]["gyro"] == "lost" for x in h if x["t"] >= lost[0])
    stale = next(x["t"] for x in h if x["states"]["gyro"] == "stale")
    record_property("stale_to_lost_s", lost[0] - stale)
    assert 2.5 <= lost[0] - 1.0 <= 6.0, lost[0]  # lost 1 s after the last frame
    assert lost[0] - stale == pytest.approx(0.7, abs=0.15)  # stale after 3 periods, lost after 1 s
    assert all(x["horizontal"] == "zero" for x in h if x["t"] >= lost[0])
    ext = r["stats"]["world"]["external_nodes"]
    record_property("missed_steps", ext["missed_steps"]["gyro"])
    assert ext["missed_steps"]["gyro"] >= 30 and ext["frames"]["gyro"] > 0 and ext["events"], ext


@pytest.mark.hil
@needs_bus
def test_killed_node_fails_a_lockstep_run(record_property):
    say_transport(record_property, "kill -9 `snorkel-hil node gyro` mid lockstep run")
    # 6 s: past the start-up even on a loaded machine (numba's kernels load in world and vehicle first)
    r = rig(
        __file__,
        "kill_node",
        {"clock": "lockstep", "duration_s": 3000.0, "kill_after_s": 6.0, "timeout_s": 5.0},
        timeout=90,
    )
    assert r["rc"] == {"vehicle": 0, "world": 1} and r["node_rc"] == -signal.SIGKILL, r  # 1: runtime error
    assert "no DONE from external node(s) gyro" in r["stderr"]["world"], r["stderr"]["world"]


if __name__ == "__main__":
    rig_main(RIGS)
