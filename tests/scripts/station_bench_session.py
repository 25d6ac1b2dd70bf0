"""The operator station (Textual Pilot) against a REAL bench: `snorkel-hil world`, `snorkel-hil vehicle`
and `snorkel-hil tether` as processes on the udp bus.  Run inside `unshare --net` (tests/test_station_bench.py);
prints one `RESULT {json}` line.  Every check reads what the vehicle published, never what was asked.

Sequence: arm, yaw -> AFSM, Table 10 preset paper-5.1-square (yaw rate 10 deg/s square) seen in the
yaw reference of the telemetry, e-stop (the real vehicle disarms: thrust setpoints and applied tau to
zero), arm again, cut the tether through its control socket (LINK LOST banner < 1 s; the vehicle goes to
failsafe after it has missed the station for 1 s), restore, arm refused in failsafe, re-arm confirmed.
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import socket
import subprocess
import sys
import threading
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from pilot_wait import wait_until  # noqa: E402

from drivers.link.config import LinkConfig  # noqa: E402
from drivers.link.loopback import free_port, unique_vehicle_id  # noqa: E402
from hil.runner import Bench  # noqa: E402
from hil.transport.bus_run import run_over_bus, snorkel_command  # noqa: E402
from station.app import StationApp  # noqa: E402
from station.model import TELEMETRY_STALE_S  # noqa: E402
from station.widgets.banner import LinkBanner  # noqa: E402
from station.widgets.dialogs import ConfirmScreen, PickScreen  # noqa: E402

SCENARIO = sys.argv[1] if len(sys.argv) > 1 else "sine-yaw-demo"
out: dict = {"scenario": SCENARIO, "steps": []}
APP: list = []


async def until(pilot, predicate, timeout_s: float, what: str) -> float:
    return await wait_until(pilot, predicate, timeout_s, what, out["steps"])


async def pick(pilot, option_id: str) -> None:
    await until(
        pilot,
        lambda: isinstance(pilot.app.screen, PickScreen) and pilot.app.screen.query("#pick"),
        2,
        f"picker for {option_id}",
    )
    screen = pilot.app.screen
    ids = [c for c, _ in screen.choices]
    screen.query_one("#pick").highlighted = ids.index(option_id)
    await pilot.press("enter")


def yaw(app):
    return next(d for d in app.model.control.dofs if d.dof == "yaw")


def events(app) -> list[str]:
    return [e.text for e in app.model.events]


def tether_ctl(port: int, line: str) -> dict:
    with socket.create_connection(("127.0.0.1", port), timeout=3) as s:
        s.sendall((line + "\n").encode())
        return json.loads(s.makefile().readline())


async def session(vid: str, tether_ep: str, ctl_port: int, log_dir: Path) -> None:
    app = StationApp(vid, link=LinkConfig("station", vid, connect=(tether_ep,)), log_dir=log_dir)
    APP.append(app)
    async with app.run_test(size=(160, 48)) as pilot:
        m = app.model
        await until(
            pilot,
            lambda: m.link_up() and m.mode is not None and m.control is not None and m.description is not None,
            30,
            "link up and the vehicle described",
        )
        out["mode_at_start"] = m.mode.mode
        out["banner_at_start"] = bool(app.query_one(LinkBanner).display)

        await pilot.press("a")
        await until(pilot, lambda: m.mode.mode == "armed", 5, "armed in telemetry")
        out["rtt_ms_after_arm"] = m.rtt_ms

        await pilot.press("3", "c")
        await pick(pilot, "afsm")
        await until(pilot, lambda: yaw(app).controller == "afsm", 5, "yaw on afsm in telemetry")
        await pilot.pause(0.3)
        out["yaw_subtitle"] = str(app.query_one("#dof-yaw").border_subtitle)

        # Table 10 preset: yaw rate 10 deg/s square.  The scenario's sine peaks at 8 deg/s; the vehicle's
        # reference model (first-order filter, Table 5) brings v_d to 10 deg/s within a few seconds.
        out["yaw_ref_v_before"] = yaw(app).reference_velocity
        await pilot.press("p")
        await pick(pilot, "paper-5.1-square")
        target = math.radians(10.0)
        await until(
            pilot,
            lambda: abs(abs(yaw(app).reference_velocity) - target) < math.radians(0.5),
            10,
            "preset yaw rate in telemetry",
        )
        await pilot.pause(0.5)
        out["yaw_ref_v_after"] = yaw(app).reference_velocity
        out["yaw_ref_on_screen"] = (
            app.query_one("#dof-yaw-info").render().plain
            if hasattr(app.query_one("#dof-yaw-info").render(), "plain")
            else str(app.query_one("#dof-yaw-info").render())
        )
        out["thrust_before_estop"] = [t.thrust_setpoint_N for t in m.thrusters.thrusters]
        if os.environ.get("SNORKEL_STATION_SVG"):  # docs/station.svg: the screen on the real vehicle, armed
            await pilot.pause(3.0)
            out["svg"] = app.save_screenshot(os.environ["SNORKEL_STATION_SVG"])
        out["tau_applied_before_estop"] = [d.tau_applied for d in m.control.dofs]
        out["thruster_table_before_estop"] = [[r.name, r.thrust_N] for r in m.thruster_rows()]

        # e-stop: one key; the real vehicle disarms and zeroes every setpoint
        await pilot.press("x")
        await until(pilot, lambda: m.mode.mode != "armed", 3, "mode leaves armed after e-stop")
        out["mode_after_estop"] = [m.mode.mode, m.mode.reason]
        await until(
            pilot,
            lambda: (
                all(t.thrust_setpoint_N == 0.0 for t in m.thrusters.thrusters)
                and all(d.tau_applied == 0.0 for d in m.control.dofs)
            ),
            3,
            "thrust zero after e-stop",
        )
        out["thrust_after_estop"] = [t.thrust_setpoint_N for t in m.thrusters.thrusters]
        out["tau_applied_after_estop"] = [d.tau_applied for d in m.control.dofs]
        # the screen follows at the next redraw (12 Hz timer), not at the message
        await until(pilot, lambda: "DISARMED" in str(app.query_one("#mode-text").render()), 2, "DISARMED on screen")
        out["mode_panel_after_estop"] = str(app.query_one("#mode-text").render())
        await pilot.pause(1.5)
        out["prop_speed_1p5s_after_estop"] = [t.prop_speed_rad_s for t in m.thrusters.thrusters]
        out["estop_reply"] = [t for t in events(app) if t.startswith("<- emergency_stop")]

        await pilot.press("a")
        await until(pilot, lambda: m.mode.mode == "armed", 5, "armed again")

        # cut the tether: banner within 1 s
        redraws: list[float] = []
        app.on_redraw = lambda _app: redraws.append(time.monotonic())
        presence_lost: list[float] = []
        real_presence = m.presence

        def presence(present: bool) -> None:
            if not present and not presence_lost:
                presence_lost.append(time.monotonic())
            real_presence(present)

        m.presence = presence  # type: ignore[method-assign]
        t_before_cut = time.monotonic()
        out["cut"] = tether_ctl(ctl_port, "cut")
        t_cut = time.monotonic()
        await until(pilot, lambda: app.query_one(LinkBanner).display, 3, "LINK LOST banner")
        t_banner = time.monotonic()
        out["banner_after_s"] = t_banner - t_cut
        app.on_redraw = None
        m.presence = real_presence  # type: ignore[method-assign]
        # where a late banner's time went: the cut's round trip, the last telemetry's arrival (the
        # station's receive clock), staleness (+TELEMETRY_STALE_S) or presence lost, and the redraws
        gaps = [b - a for a, b in zip(redraws, redraws[1:])]
        out["banner_timeline_s"] = {
            "cut_call": round(t_cut - t_before_cut, 3),
            "last_telemetry_rx": round(m.last_rx_s - t_cut, 3),
            "stale_at": round(m.last_rx_s + TELEMETRY_STALE_S - t_cut, 3),
            "presence_lost": round(presence_lost[0] - t_cut, 3) if presence_lost else None,
            "redraws": len(redraws),
            "redraw_gap_max": round(max(gaps), 3) if gaps else None,
            "last_redraw": round(redraws[-1] - t_cut, 3) if redraws else None,
        }
        out["banner_text"] = str(app.query_one(LinkBanner).render())
        await pilot.pause(2.5)  # the vehicle misses the station: lease 0.5 s + failsafe 1 s
        out["restore"] = tether_ctl(ctl_port, "restore")
        t_restore = time.monotonic()
        await until(pilot, lambda: not app.query_one(LinkBanner).display, 15, "link back")
        out["link_back_after_s"] = time.monotonic() - t_restore
        await until(pilot, lambda: m.mode.mode == "failsafe", 5, "failsafe in telemetry")
        out["mode_after_restore"] = [m.mode.mode, m.mode.reason]

        await pilot.press("a")
        await until(
            pilot,
            lambda: any(t.startswith("<- arm") and "REJECTED" in t for t in events(app)),
            5,
            "arm rejected in failsafe",
        )
        out["arm_in_failsafe"] = [t for t in events(app) if t.startswith("<- arm") and "REJECTED" in t][-1]
        out["mode_after_rejected_arm"] = m.mode.mode

        await pilot.press("r")
        await until(pilot, lambda: isinstance(app.screen, ConfirmScreen), 2, "confirmation")
        await pilot.press("n")
        await pilot.pause(0.5)
        out["mode_after_rearm_no"] = m.mode.mode
        await pilot.press("r")
        await until(pilot, lambda: isinstance(app.screen, ConfirmScreen), 2, "confirmation")
        await pilot.press("y")
        await until(pilot, lambda: m.mode.mode == "armed", 5, "re-armed")
        out["mode_final"] = [m.mode.mode, m.mode.reason]
        out["rtt_ms_final"] = m.rtt_ms
        out["events_tail"] = events(app)[-12:]


def main() -> None:
    vid = unique_vehicle_id("station-bench")
    vehicle_ep = f"tcp/127.0.0.1:{free_port()}"
    tether_ep = f"tcp/127.0.0.1:{free_port()}"
    ctl_port = free_port()
    tether = subprocess.Popen(
        snorkel_command() + ["tether", "--listen", tether_ep, "--forward", vehicle_ep, "--control", str(ctl_port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    out["tether_banner"] = tether.stdout.readline().strip() if tether.stdout else ""
    bench = Bench.load(SCENARIO, None, None, None)
    procs: list = []
    res: dict = {}

    def go() -> None:
        try:
            res["run"] = run_over_bus(
                bench,
                "realtime",
                "udp",
                keep=procs,
                extra_vehicle=["--vehicle-id", vid, "--link-listen", vehicle_ep, "--station"],
            )
        except BaseException as err:  # noqa: BLE001 - reported in the result
            res["error"] = f"{type(err).__name__}: {err}"

    runner = threading.Thread(target=go, daemon=True)
    runner.start()
    try:
        asyncio.run(session(vid, tether_ep, ctl_port, Path("/tmp")))
        out["ok"] = True
    except BaseException as err:  # noqa: BLE001 - reported
        out["ok"] = False
        out["error"] = f"{type(err).__name__}: {err}"
        out["traceback"] = traceback.format_exc()[-3000:]
        if APP:
            out["events_tail"] = events(APP[0])[-15:]
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        runner.join(30)
        tether.terminate()
        try:
            tether.wait(5)
        except subprocess.TimeoutExpired:
            tether.kill()
    out["processes"] = [
        {"pid": p.pid, "args": p.args[1] if len(p.args) > 1 else "", "exit_code": p.returncode} for p in procs
    ] + [{"pid": tether.pid, "args": "tether", "exit_code": tether.returncode}]
    out["run_error"] = res.get("error")
    if "run" in res:
        out["transport"] = res["run"][1]["transport"]
    print("RESULT " + json.dumps(out, default=str), flush=True)


if __name__ == "__main__":
    main()
