"""Pilot tests of the operator station against the fake vehicle over a real Zenoh link through a tether.

The fake vehicle runs in a thread on the rig's vehicle session; the app connects through
``drivers.link.tether.Tether`` (loopback only).  Every check reads what the vehicle published.
"""
from __future__ import annotations

import asyncio
import math
import time

import pytest

from drivers.link.config import LinkConfig
from link_rig import LinkRig
from station.app import StationApp
from station.fake_vehicle import FakeVehicle
from station.widgets.banner import LinkBanner
from station.widgets.dialogs import ConfirmScreen, PickScreen

pytestmark = pytest.mark.timeout(90)


async def until(pilot, predicate, timeout_s: float, what: str) -> float:
    t0 = time.monotonic()
    while not predicate():
        if time.monotonic() - t0 > timeout_s:
            raise AssertionError(f"timed out after {timeout_s}s waiting for {what}")
        await pilot.pause(0.02)
    return time.monotonic() - t0


def yaw(app: StationApp):
    c = app.model.control
    return next(d for d in c.dofs if d.dof == "yaw") if c is not None else None


async def pick(pilot, option_id: str) -> None:
    screen = pilot.app.screen
    assert isinstance(screen, PickScreen)
    ids = [c for c, _ in screen.choices]
    await until(pilot, lambda: screen.query("#pick"), 2, "the pick list")
    screen.query_one("#pick").highlighted = ids.index(option_id)
    await pilot.press("enter")


def events(app: StationApp) -> list[str]:
    return [e.text for e in app.model.events]


async def scenario(rig: LinkRig, fv: FakeVehicle, tmp_path) -> None:
    vid = rig.vehicle_id
    app = StationApp(vid, link=LinkConfig("station", vid, connect=(rig.tether_endpoint,)), log_dir=tmp_path)
    async with app.run_test(size=(160, 48)) as pilot:
        await until(pilot, lambda: app.model.link_up() and app.model.mode is not None, 10, "link up")
        assert app.model.mode.mode == "disarmed"
        assert not app.query_one(LinkBanner).display

        # arm: the mode on screen is the vehicle's
        await pilot.press("a")
        await until(pilot, lambda: app.model.mode.mode == "armed", 3, "armed in telemetry")

        # a rejected command shows the reason and changes nothing
        await pilot.press("a")
        await until(pilot, lambda: any("REJECTED: already armed" in t for t in events(app)), 3, "rejection")
        assert app.model.mode.mode == "armed"

        # switch yaw to AFSM
        await pilot.press("3", "c")
        await until(pilot, lambda: isinstance(app.screen, PickScreen), 2, "controller picker")
        await pick(pilot, "afsm")
        await until(pilot, lambda: yaw(app).controller == "afsm", 3, "yaw on afsm in telemetry")
        await pilot.pause(0.2)
        assert "AFSM" in str(app.query_one("#dof-yaw").border_subtitle)

        # a Table 10 preset: yaw 50 deg amplitude, 70 deg offset square
        before = yaw(app).reference_position
        await pilot.press("p")
        await until(pilot, lambda: isinstance(app.screen, PickScreen), 2, "preset picker")
        await pick(pilot, "paper-5.2-square")
        targets = (math.radians(120.0), math.radians(20.0))
        await until(pilot, lambda: any(abs(yaw(app).reference_position - t) < 1e-6 for t in targets), 3,
                    "yaw reference of the preset in telemetry")
        assert abs(before) < 1e-6

        # e-stop: one key, thrust to zero; like the real vehicle, the fake disarms
        await pilot.press("x")
        await until(pilot, lambda: app.model.mode.mode == "disarmed", 3, "disarmed after e-stop")
        assert app.model.mode.reason == "emergency stop"
        await pilot.pause(0.2)
        assert all(d.tau_applied == 0.0 for d in app.model.control.dofs)
        assert all(t.thrust_setpoint_N == 0.0 and t.prop_speed_rad_s == 0.0 for t in app.model.thrusters.thrusters)
        await pilot.press("a")
        await until(pilot, lambda: app.model.mode.mode == "armed", 3, "armed again")

        # cut the tether: LINK LOST within 1 s; the vehicle misses the station and goes to failsafe
        assert rig.tether is not None
        rig.tether.cut()
        seen = await until(pilot, lambda: app.query_one(LinkBanner).display, 3, "LINK LOST banner")
        assert seen < 1.0, f"banner after {seen:.2f}s"
        assert "LINK LOST" in str(app.query_one(LinkBanner).render())
        await pilot.pause(2.0)
        rig.tether.restore()
        back = await until(pilot, lambda: not app.query_one(LinkBanner).display, 5, "link back")
        assert back < 5.0
        await until(pilot, lambda: app.model.mode.mode == "failsafe", 3, "failsafe after the cut")

        # arm is refused in failsafe; re-arm asks first, "n" sends nothing
        await pilot.press("a")
        await until(pilot, lambda: any("REJECTED: in failsafe" in t for t in events(app)), 3, "arm refused")
        await pilot.press("r")
        await until(pilot, lambda: isinstance(app.screen, ConfirmScreen), 2, "confirmation")
        await pilot.press("n")
        await pilot.pause(0.3)
        assert app.model.mode.mode == "failsafe"
        await pilot.press("r")
        await until(pilot, lambda: isinstance(app.screen, ConfirmScreen), 2, "confirmation")
        await pilot.press("y")
        await until(pilot, lambda: app.model.mode.mode == "armed", 3, "re-armed")
    fv.check()


def test_operator_session_against_fake_vehicle(tmp_path) -> None:
    with LinkRig() as rig:
        fv = FakeVehicle(rig.vehicle_id, session=rig.vehicle, rate_hz=50).start()
        try:
            asyncio.run(scenario(rig, fv, tmp_path))
        finally:
            fv.stop()


async def _record(rig: LinkRig, tmp_path) -> str:
    vid = rig.vehicle_id
    app = StationApp(vid, link=LinkConfig("station", vid, connect=(rig.tether_endpoint,)), log_dir=tmp_path)
    async with app.run_test(size=(160, 48)) as pilot:
        await until(pilot, app.model.link_up, 10, "link up")
        await pilot.press("l")
        await until(pilot, lambda: app.model.recording, 3, "recording on")
        await pilot.press("m")
        await until(pilot, lambda: any(t.startswith("<- marker") for t in events(app)), 3, "marker reply")
        await pilot.pause(0.5)
        await pilot.press("l")
        await until(pilot, lambda: not app.model.recording, 5, "recording off")
        return app.model.log_file


def test_recording_and_marker(tmp_path) -> None:
    from drivers.logread import info

    with LinkRig() as rig:
        fv = FakeVehicle(rig.vehicle_id, session=rig.vehicle, rate_hz=50).start()
        try:
            path = asyncio.run(_record(rig, tmp_path))
        finally:
            fv.stop()
    assert path.endswith(".mcap")
    topics = {c.topic for c in info(path).channels}
    assert {f"snorkel/{rig.vehicle_id}/control", "station/cmd", "station/reply"} <= topics
    assert fv.markers and fv.markers[0].startswith("marker 1")


async def _marker_into_run_log(rig: LinkRig, run_log) -> None:
    vid = rig.vehicle_id
    app = StationApp(vid, link=LinkConfig("station", vid, connect=(rig.tether_endpoint,)), run_log=run_log)
    async with app.run_test(size=(160, 48)) as pilot:
        await until(pilot, app.model.link_up, 10, "link up")
        await pilot.press("m")
        await until(pilot, lambda: any(t.startswith("<- marker") for t in events(app)), 3, "marker reply")


def test_every_command_and_reply_goes_into_the_bench_run_log() -> None:
    """The bench hands the station its run log: commands and replies are recorded there even
    when the operator has not switched the station's own recording on."""

    class Queue:
        def __init__(self) -> None:
            self.items: list[tuple[str, object]] = []

        def put(self, topic, msg, log_time_ns) -> bool:
            self.items.append((topic, msg))
            return True

    q = Queue()
    with LinkRig() as rig:
        fv = FakeVehicle(rig.vehicle_id, session=rig.vehicle, rate_hz=50).start()
        try:
            asyncio.run(_marker_into_run_log(rig, q))
        finally:
            fv.stop()
    topics = [t for t, _ in q.items]
    vid = rig.vehicle_id
    assert f"snorkel/{vid}/station/cmd" in topics and f"snorkel/{vid}/station/reply" in topics, topics
    cmd = next(m for t, m in q.items if t.endswith("/station/cmd"))
    reply = next(m for t, m in q.items if t.endswith("/station/reply"))
    assert cmd.WhichOneof("kind") == "marker" and reply.id == cmd.id and reply.applied
