"""Vehicle and world kills on a REAL real-time bench (issue 14): world, vehicle and tether as processes
on the udp bus (hil.bench_run.RecordedBusRun, the operator's configuration: the vehicle starts disarmed
and waits for a station), the operator station (station.app.StationApp under Textual's Pilot) connected
through the tether, and a raw listener on the bus.  Run inside `unshare --net`
(tests/test_crash_vehicle.py); prints one `RESULT {json}` line.  Every check reads what the processes
put on the bus or the link, never what was asked.

Sequence: arm from the station, thrust on the bus; SIGKILL the vehicle: the world's setpoint watchdog
zeroes every thruster (THR_STATUS on the bus: setpoint 0 with the timeout bit) and the station shows
LINK LOST from the link alone; restart the vehicle with its own command line
(hil.bench_run.restart_process), as an operator would: the same station, never restarted, shows it
present again, disarmed, and no thruster turns (bus) until the operator arms; arm: thrust again.
Then SIGKILL the world: the vehicle reports every node lost and zero thrust (its telemetry).
"""

from __future__ import annotations

import asyncio
import json
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from pilot_wait import wait_until  # noqa: E402

from drivers.bus import BusHandle  # noqa: E402
from drivers.can_codec import CanCodec  # noqa: E402
from drivers.link.config import LinkConfig  # noqa: E402
from drivers.nodes import FAULT_TIMEOUT  # noqa: E402
from hil.bench_run import RecordedBusRun, bench_process, restart_process, stop_processes  # noqa: E402
from hil.recorder_kills import descendants  # noqa: E402
from hil.runner import Bench  # noqa: E402
from station.app import StationApp  # noqa: E402
from station.widgets.banner import LinkBanner  # noqa: E402

THRUSTERS = ("PORT", "STBD", "VFWD", "VAFT")
out: dict = {"steps": []}
WORK = Path(tempfile.mkdtemp(prefix="vehicle-kill-"))


class BusListener:
    """Every THR_SETPOINT_* and THR_STATUS_* frame on the bus, with its arrival (monotonic s)."""

    def __init__(self, port: int) -> None:
        self.codec = CanCodec()
        names = [f"THR_{k}_{t}" for k in ("SETPOINT", "STATUS") for t in THRUSTERS]
        self.names = {self.codec.frame_id(n): n for n in names}
        self.handle = BusHandle("udp", None, port)
        self.frames: list[tuple[float, str, dict]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.handle.recv(0.05)
            except Exception:  # noqa: BLE001 - a receive error is counted by the handle; keep listening
                continue
            if msg is not None and msg.arbitration_id in self.names:
                _, sig = self.codec.decode(msg.arbitration_id, bytes(msg.data))
                self.frames.append((time.monotonic(), self.names[msg.arbitration_id], sig))

    def since(self, t: float, prefix: str) -> list[tuple[float, str, dict]]:
        return [f for f in list(self.frames) if f[0] >= t and f[1].startswith(prefix)]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.handle.shutdown()


async def until(pilot, predicate, timeout_s: float, what: str) -> float:
    return await wait_until(pilot, predicate, timeout_s, what, out["steps"])


def turning(bus: BusListener, t: float) -> bool:
    """Some thruster's status since ``t`` shows a non-zero speed setpoint."""
    return any(abs(s["prop_speed_setpoint_rad_s"]) > 1e-9 for _, _, s in bus.since(t, "THR_STATUS_"))


async def session(rb: RecordedBusRun, procs: list, bench: Bench, bus: BusListener) -> None:
    timeout_s = bench.thrusters.model.setpoint_timeout_s
    out["setpoint_timeout_s"] = timeout_s
    link = LinkConfig("station", rb.vid, connect=(rb.tether_ep,), security=rb.station_security())
    app = StationApp(rb.vid, link=link, log_dir=WORK)
    async with app.run_test(size=(160, 48)) as pilot:
        m = app.model
        banner = app.query_one(LinkBanner)
        await until(pilot, lambda: m.link_up() and m.mode is not None and m.description is not None, 40, "link up")
        out["mode_at_start"] = m.mode.mode
        await pilot.press("a")
        await until(pilot, lambda: m.mode.mode == "armed", 5, "armed")
        t_armed = time.monotonic()
        await until(pilot, lambda: turning(bus, t_armed), 5, "thrusters turn after arm (bus)")

        # ---- SIGKILL the vehicle ----
        vehicle = bench_process(procs, "vehicle")
        t_kill = time.monotonic()
        os.kill(vehicle.pid, signal.SIGKILL)
        vehicle.wait(5)
        await until(pilot, lambda: banner.display, 10, "LINK LOST banner after the vehicle's SIGKILL")
        out["link_lost_after_s"] = time.monotonic() - t_kill
        out["banner_text"] = str(banner.render())
        out["present_after_kill"] = m.present
        await pilot.pause(1.0)
        setpoints = [f for f in bus.frames if f[1].startswith("THR_SETPOINT_") and f[0] < t_kill]
        t_last = max(f[0] for f in setpoints)
        zeroed = {}
        for t, name, s in bus.since(t_kill, "THR_STATUS_"):
            if s["prop_speed_setpoint_rad_s"] == 0.0 and int(s["fault_bits"]) & FAULT_TIMEOUT:
                zeroed.setdefault(name, t - t_last)
        out["watchdog_zero_after_last_setpoint_s"] = zeroed
        out["setpoints_after_kill"] = len([f for f in bus.since(t_kill + 0.05, "THR_SETPOINT_")])

        # ---- restart it, as an operator would ----
        t_restart = time.monotonic()
        restart_process(procs, "vehicle", WORK, stderr=WORK / "vehicle-restart.err")
        await until(pilot, lambda: m.link_up() and not banner.display, 60, "the same station sees the vehicle again")
        out["back_after_s"] = time.monotonic() - t_restart
        await until(pilot, lambda: m.mode.mode == "disarmed", 5, "restarted vehicle reports disarmed")
        out["mode_after_restart"] = [m.mode.mode, m.mode.reason]
        await pilot.pause(2.0)  # the restarted vehicle runs disarmed for a while: nothing may turn
        t_arm = time.monotonic()
        status = bus.since(t_restart, "THR_STATUS_")
        new_setpoints = bus.since(t_restart, "THR_SETPOINT_")
        out["disarmed_status_frames"] = len(status)
        out["disarmed_setpoint_frames"] = len(new_setpoints)
        out["disarmed_max_speed_setpoint"] = max(abs(s["prop_speed_setpoint_rad_s"]) for _, _, s in status)
        # the propellers spin down from the kill (first-order, 0.1 s): measured from when the new vehicle sends
        first_new = min((f[0] for f in new_setpoints), default=t_arm)
        late = [s for t, _, s in status if t >= first_new]
        out["disarmed_max_speed_rad_s"] = max((abs(s["prop_speed_rad_s"]) for s in late), default=None)
        out["disarmed_max_thrust_setpoint"] = max(
            (abs(v) for _, _, s in new_setpoints for k, v in s.items() if "step" not in k), default=None
        )
        await pilot.press("a")
        await until(pilot, lambda: m.mode.mode == "armed", 5, "armed again")
        await until(pilot, lambda: turning(bus, t_arm), 5, "thrusters turn after the re-arm (bus)")

        # ---- SIGKILL the world ----
        world = bench_process(procs, "world")
        t_wkill = time.monotonic()
        os.kill(world.pid, signal.SIGKILL)
        world.wait(5)
        await until(
            pilot,
            lambda: m.nodes.nodes and all(n.state == "lost" for n in m.nodes.nodes) and m.nodes.stamp_ns > 0,
            10,
            "every node lost (vehicle telemetry)",
        )
        out["all_lost_after_s"] = time.monotonic() - t_wkill
        out["nodes_after_world_kill"] = {n.name: n.state for n in m.nodes.nodes}
        await until(
            pilot,
            lambda: all(t.thrust_setpoint_N == 0.0 for t in m.thrusters.thrusters),
            5,
            "zero thrust setpoints (vehicle telemetry)",
        )
        out["thrust_zero_after_s"] = time.monotonic() - t_wkill
        await pilot.pause(1.0)
        out["thrust_after_world_kill"] = [t.thrust_setpoint_N for t in m.thrusters.thrusters]
        out["tau_after_world_kill"] = [d.tau_applied for d in m.control.dofs]
        out["vehicle_link_up_after_world_kill"] = m.link_up()
        out["mode_after_world_kill"] = [m.mode.mode, m.mode.reason]
        out["events_tail"] = [e.text for e in m.events][-15:]


def main() -> None:
    bench = Bench.load("paper-5.1-square", None, None, None)
    from drivers.link.security import ensure_bench_secrets

    secrets = ensure_bench_secrets(WORK / "secrets")  # the bench's default link: TLS, passwords, ACL
    rb = RecordedBusRun(bench, "realtime", "udp", None, headless=False, secrets=secrets)  # --station: disarmed

    def during(procs: list, runner: threading.Thread) -> None:
        bus = None
        try:
            deadline = time.monotonic() + 30
            while bench_process(procs, "world") is None and time.monotonic() < deadline:
                time.sleep(0.02)
            args = bench_process(procs, "world").args
            bus = BusListener(int(args[args.index("--port") + 1]))
            asyncio.run(session(rb, procs, bench, bus))
            out["ok"] = True
        except BaseException as err:  # noqa: BLE001 - reported
            out["ok"] = False
            out["error"] = f"{type(err).__name__}: {err}"
            out["traceback"] = traceback.format_exc()[-3000:]
        finally:
            if bus is not None:
                bus.close()
            stop_processes(procs, runner)
            out["exit_codes"] = {" ".join(p.args[1:2]) + f"#{i}": p.returncode for i, p in enumerate(procs)}

    try:
        rb.run(during)
    except Exception as err:  # noqa: BLE001 - the killed processes make the bus run report failure
        out["run_error"] = f"{type(err).__name__}: {str(err)[:300]}"
    time.sleep(0.3)
    out["left"] = list(descendants(os.getpid()).values())
    err = WORK / "vehicle-restart.err"
    out["restart_stderr"] = err.read_text()[-2000:] if err.exists() else None
    out["restart_stats"] = sorted(p.name for p in WORK.iterdir() if p.is_file())
    out["tls"] = rb.tether_ep.startswith("tls/")
    shutil.rmtree(WORK, ignore_errors=True)
    print("RESULT " + json.dumps(out, default=str), flush=True)


if __name__ == "__main__":
    main()
