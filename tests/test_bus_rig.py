"""HIL test rig: world and vehicle processes on one bus, run from inside a private namespace.

The other tests/test_bus_*.py import this. A *rig* is a function that runs inside the bus's
network namespace (`python tests/test_bus_X.py --rig NAME JSON` under `unshare --net`, lo only,
224.0.0.0/4 -> lo; directly when vcan0 exists), starts `snorkel-hil world` / `snorkel-hil vehicle`
as OS processes, does its measurement and prints one JSON line. `rig()` runs it in a session of
its own and afterwards checks that nothing of that session is left (no orphan); whatever is left
is killed and the test fails.

Tests here: the vehicle side never imports the plant; world and vehicle end cleanly on
SIGINT/SIGTERM (exit 0 within seconds, no orphan, the bus socket released), and `run` forwards
SIGTERM to both sides.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from drivers import netns
from drivers.bus import free_udp_port, vcan_available

ROOT = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent
ENV = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
ENV.pop("SNORKEL_BUS", None)
VCAN = vcan_available()
TRANSPORT = "vcan" if VCAN else "udp"  # every test says which bus it ran on (id, property, print)
CAN_NS_OK = VCAN or (
    os.geteuid() == 0
    and bool(shutil.which("unshare"))
    and bool(shutil.which("ip"))
    and subprocess.run(netns.private_netns_command(["true"]), capture_output=True).returncode == 0
)
needs_bus = pytest.mark.skipif(not CAN_NS_OK, reason="needs vcan0, or root + unshare + ip for a private namespace")


def snorkel() -> list[str]:
    exe = Path(sys.executable).parent / "snorkel-hil"
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "drivers.cli"]


def say_transport(record_property, what: str = "") -> None:
    record_property("transport", TRANSPORT)
    print(f"[bus transport: {TRANSPORT}] {what}")


def _group_alive(pgid: int) -> list[int]:
    """Live (non-zombie) processes of process group `pgid` (a zombie has ended; PID 1 here may not reap)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                st = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(st[2]) == pgid and st[0] != "Z":
                out.append(int(d.name))
    return out


def rig(test_file: str | Path, name: str, params: dict, timeout: float) -> dict:
    """Run rig `name` of `test_file` in a fresh private namespace (udp) and return its JSON."""
    cmd = [sys.executable, str(test_file), "--rig", name, json.dumps(params)]
    if TRANSPORT == "udp":
        cmd = netns.private_netns_command(cmd)
    p = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV, cwd=ROOT, start_new_session=True
    )
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        out, err = p.communicate()
        raise AssertionError(f"rig {name} did not finish within {timeout} s\n{err[-3000:]}") from None
    finally:
        if _group_alive(p.pid):
            time.sleep(0.5)
        left = _group_alive(p.pid)
        if left:
            os.killpg(p.pid, signal.SIGKILL)
            time.sleep(0.2)
    assert not left, f"rig {name}: processes {left} of its session outlived it (orphans), killed"
    assert p.returncode == 0, f"rig {name} exited {p.returncode}:\n{err[-4000:]}"
    return json.loads(out.strip().splitlines()[-1])


# ------------------------------------------------------------------ inside the namespace
class Pair:
    """`snorkel-hil vehicle` and `snorkel-hil world` on one bus (started in that order)."""

    def __init__(
        self,
        scenario: str,
        controller: str,
        clock: str,
        tmp: Path,
        world_args=(),
        vehicle_args=(),
        port: int | None = None,
        timeout_s: float = 5.0,
    ):
        self.tmp = tmp
        self.port = port or (free_udp_port() if TRANSPORT == "udp" else None)
        common = [
            scenario,
            "--controller",
            controller,
            "--bus",
            TRANSPORT,
            "--clock",
            clock,
            "--timeout",
            str(timeout_s),
        ] + (["--port", str(self.port)] if self.port else [])
        self.procs: dict[str, subprocess.Popen] = {}
        self.err: dict[str, Path] = {}
        for side, extra in (("vehicle", list(vehicle_args)), ("world", list(world_args))):
            self.err[side] = tmp / f"{side}.err"
            self.procs[side] = subprocess.Popen(
                snorkel()
                + [side]
                + common
                + extra
                + ["--record", str(tmp / f"{side}.npz"), "--stats", str(tmp / f"{side}.json")],
                stdout=subprocess.DEVNULL,
                stderr=open(self.err[side], "w"),
                env=ENV,
            )

    @property
    def pids(self) -> dict[str, int]:
        return {s: p.pid for s, p in self.procs.items()}

    def wait(self, timeout: float) -> dict[str, int | None]:
        deadline = time.monotonic() + timeout
        for p in self.procs.values():
            try:
                p.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        return {s: p.poll() for s, p in self.procs.items()}

    def stop(self) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                p.kill()
                p.wait(5)

    def stats(self, side: str) -> dict:
        f = self.tmp / f"{side}.json"
        return json.loads(f.read_text()) if f.exists() else {}

    def stderr(self, side: str) -> str:
        return self.err[side].read_text()[-3000:] if self.err[side].exists() else ""


def udp_sockets(pid: int) -> list[dict]:
    """UDP sockets of `pid` with their kernel drop counters (/proc/self/net/udp of this namespace)."""
    from hil.soak_watch import udp_sockets as sockets

    return sockets(pid)


def udp_ports_bound(port: int) -> int:
    """How many sockets of this namespace are bound to `port`."""
    from drivers.bus import udp_socket_table

    return sum(1 for row in udp_socket_table() if row["local"].endswith(f":{port:04X}"))


def short_scenario(
    base: str, tmp: Path, duration_s: float, window_s: float = 2.0, name: str | None = None, extra: str = ""
) -> str:
    """A copy of scenario `base` with another duration (a .toml path in tmp)."""
    from hil.config import scenario_copy

    path = scenario_copy(base, duration_s, tmp, name or base + "-short", window_s)
    if extra:
        path.write_text(path.read_text() + extra)
    return str(path)


def rig_main(rigs: dict) -> None:
    """`python tests/test_bus_X.py --rig NAME JSON`: run a rig, print its JSON as the last line."""
    if len(sys.argv) != 4 or sys.argv[1] != "--rig" or sys.argv[2] not in rigs:
        sys.exit(f"usage: {sys.argv[0]} --rig {{{','.join(rigs)}}} JSON")
    if TRANSPORT == "udp" and not netns.in_private_netns():
        sys.exit("rig: not in a private network namespace")
    tmp = Path(tempfile.mkdtemp(prefix="snorkel-rig-"))
    try:
        res = rigs[sys.argv[2]](json.loads(sys.argv[3]), tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(json.dumps(res))


# ------------------------------------------------------------------ rigs of this file
def rig_signal(params: dict, tmp: Path) -> dict:
    """World + vehicle in `clock`; `after_s` after both are on the bus, send `sig` to both; how they
    end, and the bus after.  (From start-up instead, a loaded machine's start-up could outlast
    `after_s`: both were stopped before their bus was open, with nothing to write.)"""
    scen = short_scenario("paper-5.1-square", tmp, params["duration_s"])
    pair = Pair(scen, "afsm", params["clock"], tmp)
    try:
        deadline = time.monotonic() + 60.0
        while pair.port and udp_ports_bound(pair.port) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(params["after_s"])
        running = {s: p.poll() is None for s, p in pair.procs.items()}
        bound_before = udp_ports_bound(pair.port) if pair.port else None
        sig = getattr(signal, params["sig"])
        t0 = time.monotonic()
        for p in pair.procs.values():
            p.send_signal(sig)
        rcs = pair.wait(10.0)
        ended_s = time.monotonic() - t0
        return {
            "running_before": running,
            "rc": rcs,
            "ended_s": ended_s,
            "bound_before": bound_before,
            "bound_after": udp_ports_bound(pair.port) if pair.port else None,
            "stats_written": {s: bool(pair.stats(s)) for s in pair.procs},
            "stderr": {s: pair.stderr(s) for s in pair.procs},
        }
    finally:
        pair.stop()


def wait_for_frame(bus, ids, timeout_s: float = 60.0, what: str = "frame") -> None:
    """Read ``bus`` until a frame whose id is in ``ids`` comes (RuntimeError naming ``what`` after
    ``timeout_s``): a rig's step timed from the run itself, not from start-up, whose length is the
    machine's load."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = bus.recv(0.5)
        if m is not None and m.arbitration_id in ids:
            return
    raise RuntimeError(f"no {what} on the bus within {timeout_s:g} s")


def rig_run_sigterm(params: dict, tmp: Path) -> dict:
    """`snorkel-hil run --transport realtime` gets SIGTERM: do its world and vehicle end too?"""
    scen = short_scenario("paper-5.1-square", tmp, 20.0)
    p = subprocess.Popen(
        snorkel() + ["run", scen, "--transport", "realtime", "--bus", TRANSPORT, "--json"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    try:
        time.sleep(params["after_s"])
        kids = [int(x) for x in Path(f"/proc/{p.pid}/task/{p.pid}/children").read_text().split()]
        p.send_signal(getattr(signal, params["sig"]))
        t0 = time.monotonic()
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            pass
        parent_s = time.monotonic() - t0
        time.sleep(1.0)
        alive = [k for k in kids if k in _group_alive(os.getpgid(0))]
        return {"rc": p.poll(), "parent_s": parent_s, "children": kids, "children_alive_1s_after": alive}
    finally:
        for k in locals().get("kids", []):
            try:
                os.kill(k, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if p.poll() is None:
            p.kill()
        p.wait()


def rig_world_alone(params: dict, tmp: Path) -> dict:
    """`snorkel-hil world` with no vehicle on the bus: `sig` after `after_s`, while it waits for the
    vehicle's boot-up heartbeat (or still starts up); how it ends."""
    scen = short_scenario("paper-5.1-square", tmp, 60.0)
    port = free_udp_port() if TRANSPORT == "udp" else None
    p = subprocess.Popen(
        snorkel()
        + ["world", scen, "--controller", "afsm", "--bus", TRANSPORT, "--clock", "lockstep"]
        + (["--port", str(port)] if port else [])
        + ["--stats", str(tmp / "world.json")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    try:
        time.sleep(params["after_s"])
        running = p.poll() is None
        t0 = time.monotonic()
        p.send_signal(getattr(signal, params["sig"]))
        try:
            _, err = p.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            _, err = p.communicate()
        stats = tmp / "world.json"
        return {
            "running_before": running,
            "rc": p.returncode,
            "ended_s": time.monotonic() - t0,
            "stderr": err[-2000:],
            "stats": json.loads(stats.read_text()) if stats.exists() else None,
        }
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(5)


RIGS = {"signal": rig_signal, "run_sigterm": rig_run_sigterm, "world_alone": rig_world_alone}


# ------------------------------------------------------------------ tests
def test_vehicle_side_never_imports_the_plant():
    """The controller process knows only what arrives on CAN: importing the vehicle side
    (vehicle loop, VehicleSoftware, inputs, health, and the Bench the vehicle process loads its
    configs with) must not import hil.plant or hil.world."""
    code = (
        "import sys; import hil.transport.vehicle_loop, hil.vehicle, hil.vehicle_inputs, hil.health, hil.runner; "
        "print(sorted(m for m in ('hil.plant', 'hil.world', 'hil.sensors') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]", out.stdout


@pytest.mark.hil
@needs_bus
@pytest.mark.parametrize("clock", ["realtime", "lockstep"])
@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_processes_end_cleanly_on_signal(sig, clock, record_property):
    """SIGINT/SIGTERM to world and vehicle mid-run: both exit 0 within a few seconds, write their
    stats, leave no child, and the bus socket is released (nothing bound to the run's port)."""
    say_transport(record_property, f"{sig} {clock}")
    # lockstep runs ~50x real time: a long scenario, so both are still running when the signal comes
    dur = 60.0 if clock == "realtime" else 3000.0
    r = rig(__file__, "signal", {"sig": sig, "clock": clock, "duration_s": dur, "after_s": 4.0}, timeout=60)
    print(json.dumps({k: v for k, v in r.items() if k != "stderr"}))
    assert all(r["running_before"].values()), r
    assert r["rc"] == {"vehicle": 0, "world": 0}, r["stderr"]
    from hil.transport.bus_run import STOP_GRACE_S

    # within the grace a parent gives them before SIGKILL (they write their records first; 3.2 s seen
    # under load in a fresh-clone make test, where the bound was 3.0 s)
    assert r["ended_s"] < STOP_GRACE_S, r
    assert all(r["stats_written"].values()), r
    if TRANSPORT == "udp":
        assert r["bound_before"] == 2 and r["bound_after"] == 0, r
    record_property("exit_s", r["ended_s"])


@pytest.mark.hil
@needs_bus
def test_world_waiting_for_its_vehicle_ends_at_once_on_sigterm(record_property):
    """SIGTERM while the world starts up or waits for the vehicle's boot-up heartbeat (none comes):
    it exits 0 within seconds with its stats (stopped at step 0), not after the 10 s boot-up timeout."""
    say_transport(record_property)
    r = rig(__file__, "world_alone", {"sig": "SIGTERM", "after_s": 2.0}, timeout=60)
    assert r["running_before"], r
    assert r["rc"] == 0, r["stderr"]
    assert r["ended_s"] < 3.0, r
    assert r["stats"] is not None and r["stats"]["stopped_at_step"] == 0, r


@pytest.mark.hil
@needs_bus
def test_run_sigterm_ends_world_and_vehicle(record_property):
    """SIGTERM to `snorkel-hil run --transport realtime` (the parent only): its world and vehicle
    processes end with it, no orphan keeps the bus."""
    say_transport(record_property)
    r = rig(__file__, "run_sigterm", {"sig": "SIGTERM", "after_s": 4.0}, timeout=60)
    print(r)
    assert len(r["children"]) == 2, r
    from hil.transport.bus_run import STOP_GRACE_S

    # the parent ends within its children's grace (they write their records first) plus 1 s
    assert r["rc"] is not None and r["parent_s"] < STOP_GRACE_S + 1.0, r
    assert r["children_alive_1s_after"] == [], r


if __name__ == "__main__":
    rig_main(RIGS)
