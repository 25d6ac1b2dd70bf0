"""Pilot tests of the operator station against the real vehicle software in the loop (SIL).

``hil.vehicle_sil.SilVehicle``: the world in the vehicle's process, the same ``VehicleSoftware``
and ``VehicleLink`` as `snorkel-hil vehicle --station`, stepped in real time by a thread; the app
connects through ``hil.tether.Tether`` (loopback only).  Every check reads what the vehicle
published, and the event panel is checked to show each reply in its visible rows.
"""

from __future__ import annotations

import asyncio
import math

import pytest
from pilot_wait import wait_until
from textual.widgets import Label

from drivers.link.config import LinkConfig
from drivers.link.impairment import Impairment
from drivers.link.loopback import free_port, unique_vehicle_id
from drivers.link.tether import Tether
from hil.vehicle_sil import SilVehicle
from station.app import StationApp
from station.widgets.banner import LinkBanner
from station.widgets.dialogs import ConfirmScreen, FaultScreen, PickScreen, ReferenceScreen
from station.widgets.event_log import EventLog

pytestmark = pytest.mark.timeout(120)
until = wait_until


def dof(app: StationApp, name: str):
    return next(d for d in app.model.control.dofs if d.dof == name)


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


async def reference_dialog_says(pilot, app: StationApp, title: str, amplitude_label: str) -> None:
    """`e` opens the reference dialog of the selected DOF with this title and amplitude unit; Escape."""
    await pilot.press("e")
    await until(pilot, lambda: isinstance(app.screen, ReferenceScreen), 2, "reference dialog")
    labels = [str(w.render()) for w in app.screen.query(Label)]
    assert title in labels and amplitude_label in labels, labels
    await pilot.press("escape")
    await until(pilot, lambda: not isinstance(app.screen, ReferenceScreen), 2, "reference dialog closed")


def events(app: StationApp) -> list[str]:
    return [e.text for e in app.model.events]


async def reply_on_screen(pilot, app: StationApp, prefix: str, timeout_s: float = 4.0) -> str:
    """The reply to the last command starting with ``prefix`` is in the event panel's visible rows."""
    log = app.query_one(EventLog)
    await until(pilot, lambda: any(t.startswith(prefix) for t in events(app)), timeout_s, f"reply {prefix}")
    text = [t for t in events(app) if t.startswith(prefix)][-1]
    # the rows on screen, not the last few written: a fault's reply is followed at once by node events
    await until(
        pilot, lambda: log.newest_visible() and any(text in row for row in log.visible_text()), 2, f"{prefix} visible"
    )
    return text


class SilRig:
    """SIL vehicle + tether; closes both."""

    def __init__(self, scenario: str = "sine-yaw-demo") -> None:
        self.vid = unique_vehicle_id("pilot-sil")
        ep = f"tcp/127.0.0.1:{free_port()}"
        self.sil = SilVehicle(self.vid, ep, scenario=scenario, seed=1)
        self.tether = Tether("tcp/127.0.0.1:0", ep, Impairment(), seed=1)

    def __enter__(self) -> SilRig:
        self.tether.__enter__()
        self.sil.start()
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self.sil.stop()
        finally:
            self.tether.__exit__(*exc)

    def app(self, tmp_path, **kw) -> StationApp:
        return StationApp(
            self.vid, link=LinkConfig("station", self.vid, connect=(self.tether.endpoint,)), log_dir=tmp_path, **kw
        )


async def operator_session(rig: SilRig, tmp_path) -> dict:
    app = rig.app(tmp_path)
    seen: dict = {}
    async with app.run_test(size=(160, 48)) as pilot:
        try:
            await _operator_session(rig, app, pilot, seen)
        except AssertionError as err:  # what the session had reached, and what the operator saw then
            raise AssertionError(
                f"{err}\nseen so far: {seen}\nlast events: {events(app)[-10:]}"
                f"\nevent rows on screen: {app.query_one(EventLog).visible_text()}"
            ) from err
    return seen


async def _operator_session(rig: SilRig, app: StationApp, pilot, seen: dict) -> None:
    m = app.model
    await until(
        pilot,
        lambda: (
            m.link_up()
            and m.mode is not None
            and m.control is not None
            and m.nodes is not None
            and m.description is not None
        ),
        15,
        "link up and the vehicle described",
    )
    assert m.mode.mode == "disarmed" and not app.query_one(LinkBanner).display
    # the DOF panels are the vehicle's DOFs, in its order (its snapshot), not a station list
    await until(pilot, lambda: [p.dof for p in app.query("DofPanel")] == list(m.description.dofs), 2, "panels")
    # the RTT comes from the late-joiner query every second, before any command was sent
    await until(pilot, lambda: not math.isnan(m.rtt_ms), 3, "RTT from the config query")
    # node table: the DBC's ids, ages >= 0 on the vehicle's one clock
    ids = {r.name: r.node_id for r in m.node_rows()}
    assert ids == {n.name: n.node_id for n in m.description.nodes}
    assert sorted(ids.values()) == list(range(1, 9))
    assert all(r.heartbeat_age_s >= 0.0 for r in m.node_rows())
    # disarmed: references hold (zero error, nothing integrates) and no SAT anywhere
    await pilot.pause(1.0)
    assert all(abs(d.position_error) < 1e-9 and not d.saturated for d in m.control.dofs)
    assert not any(t.saturated for t in m.thrusters.thrusters)
    # ... and the screen says so, in the vehicle's words (its snapshot)
    assert m.description.while_disarmed and all(
        m.description.while_disarmed in str(p.border_subtitle) for p in app.query("DofPanel")
    )

    await pilot.press("a")
    await until(pilot, lambda: m.mode.mode == "armed", 3, "armed in telemetry")
    seen["arm"] = await reply_on_screen(pilot, app, "<- arm")
    await pilot.pause(0.2)
    assert not any(m.description.while_disarmed in str(p.border_subtitle) for p in app.query("DofPanel"))

    await pilot.press("3", "c")
    await pick(pilot, "afsm")
    await until(pilot, lambda: dof(app, "yaw").controller == "afsm", 3, "yaw on afsm in telemetry")
    await pilot.pause(0.2)
    assert "AFSM" in str(app.query_one("#dof-yaw").border_subtitle)

    # the reference dialog asks in what the vehicle says the DOF's reference prescribes (it keeps
    # that kind): sine-yaw-demo's yaw reference is a rate, in deg/s
    assert dof(app, "yaw").reference_kind == "velocity"
    await reference_dialog_says(pilot, app, "Reference for yaw (velocity, deg/s)", "amplitude deg/s")

    # a Table 10 preset named by the vehicle (yaw 50 deg square about 70 deg): the vehicle's filtered
    # reference leaves its start towards 20 or 120 deg
    await pilot.press("p")
    await pick(pilot, "paper-5.2-square")
    seen["preset"] = await reply_on_screen(pilot, app, "<- set_reference")
    start = dof(app, "yaw").reference_position
    await until(
        pilot,
        lambda: abs(dof(app, "yaw").reference_position - start) > math.radians(10),
        8,
        "yaw reference of the preset in telemetry",
    )
    # ... a heading now, and the dialog follows the vehicle's word
    assert dof(app, "yaw").reference_kind == "position"
    await reference_dialog_says(pilot, app, "Reference for yaw (position, deg)", "amplitude deg")

    # the fault dialog offers exactly the world's kinds; its default (silence on the first node) goes
    # through the vehicle to the world: applied, and the node table shows ok -> stale/lost -> ok
    await pilot.press("f")
    await until(pilot, lambda: isinstance(app.screen, FaultScreen), 2, "fault dialog")
    from drivers.nodes import FAULT_KINDS

    assert [k for k, _ in app.screen.kinds] == list(FAULT_KINDS)
    node = app.screen.nodes[0]
    await pilot.press("enter")
    seen["fault"] = await reply_on_screen(pilot, app, "<- inject_fault")
    assert "applied" in seen["fault"] and "REJECTED" not in seen["fault"], seen["fault"]
    state = lambda: next(r.state for r in m.node_rows() if r.name == node)  # noqa: E731
    seen["fault_seen_s"] = await until(pilot, lambda: state() in ("stale", "lost"), 3, f"{node} stale/lost")
    seen["fault_back_s"] = await until(pilot, lambda: state() == "ok", 10, f"{node} ok again")
    assert any(f"node {node}: ok -> " in t for t in events(app))
    assert any(f"inject_fault silence on {node}" in t for t in events(app))  # the vehicle's event

    # e-stop: one key; the real vehicle disarms and zeroes thrust; references hold again
    await pilot.press("x")
    await until(pilot, lambda: m.mode.mode == "disarmed", 3, "disarmed after e-stop")
    assert m.mode.reason == "emergency stop"
    seen["estop"] = await reply_on_screen(pilot, app, "<- emergency_stop")
    await until(
        pilot,
        lambda: (
            all(t.thrust_setpoint_N == 0.0 for t in m.thrusters.thrusters)
            and all(d.tau_applied == 0.0 and not d.saturated for d in m.control.dofs)
        ),
        3,
        "thrust zero",
    )
    await pilot.pause(0.5)
    assert all(abs(d.position_error) < 1e-9 for d in m.control.dofs)
    await pilot.press("a")
    await until(pilot, lambda: m.mode.mode == "armed", 3, "armed again")

    # cut the tether: LINK LOST within 1 s; the vehicle misses the station and goes to failsafe
    rig.tether.cut()
    seen["banner_s"] = await until(pilot, lambda: app.query_one(LinkBanner).display, 3, "LINK LOST banner")
    assert "LINK LOST" in str(app.query_one(LinkBanner).render())
    await pilot.pause(2.0)
    rig.tether.restore()
    await until(pilot, lambda: not app.query_one(LinkBanner).display, 8, "link back")
    await until(pilot, lambda: m.mode.mode == "failsafe", 4, "failsafe after the cut")

    # arm is refused in failsafe; re-arm asks first, "n" sends nothing
    await pilot.press("a")
    seen["arm_failsafe"] = await reply_on_screen(pilot, app, "<- arm: REJECTED")
    await pilot.press("r")
    await until(pilot, lambda: isinstance(app.screen, ConfirmScreen), 2, "confirmation")
    await pilot.press("n")
    await pilot.pause(0.3)
    assert m.mode.mode == "failsafe"
    await pilot.press("r")
    await until(pilot, lambda: isinstance(app.screen, ConfirmScreen), 2, "confirmation")
    await pilot.press("y")
    await until(pilot, lambda: m.mode.mode == "armed", 3, "re-armed")


def test_operator_session_against_the_sil_vehicle_shows_every_reply(tmp_path) -> None:
    with SilRig() as rig:
        seen = asyncio.run(operator_session(rig, tmp_path))
        rig.sil.check()
    assert seen["banner_s"] < 1.0, seen
    assert "in failsafe" in seen["arm_failsafe"]
    # the documented time (docs/station.md): a silenced node is stale within a few heartbeat periods
    assert seen["fault_seen_s"] < 1.5, seen


async def _record(rig: SilRig, tmp_path) -> str:
    app = rig.app(tmp_path)
    async with app.run_test(size=(160, 48)) as pilot:
        await until(pilot, app.model.link_up, 10, "link up")
        await pilot.press("l")
        await until(pilot, lambda: app.model.recording, 3, "recording on")
        await pilot.press("m")
        await reply_on_screen(pilot, app, "<- marker")
        await pilot.pause(0.5)
        await pilot.press("l")
        await until(pilot, lambda: not app.model.recording, 5, "recording off")
        return app.model.log_file


def test_station_recording_holds_commands_and_replies_under_the_run_log_topics(tmp_path) -> None:
    from drivers.logread import info

    with SilRig() as rig:
        path = asyncio.run(_record(rig, tmp_path))
        markers = [e for e in rig.sil.link.events if e.startswith("MARKER: marker 1")]
    assert path.endswith(".mcap")
    topics = {c.topic for c in info(path).channels}
    vid = rig.vid
    assert {f"snorkel/{vid}/control", f"snorkel/{vid}/station/cmd", f"snorkel/{vid}/station/reply"} <= topics
    assert markers, rig.sil.link.events


class _Queue:
    """A stand-in for the bench's RecorderQueue (``put`` only); empty at first, as the real one."""

    def __init__(self) -> None:
        self.items: list[tuple[str, object]] = []

    def __len__(self) -> int:  # the real RecorderQueue is falsy while empty: the app must not care
        return 0

    def put(self, topic, msg, log_time_ns) -> bool:
        self.items.append((topic, msg))
        return True


async def _commands_into_run_log(rig: SilRig, run_log) -> None:
    app = StationApp(rig.vid, link=LinkConfig("station", rig.vid, connect=(rig.tether.endpoint,)), run_log=run_log)
    async with app.run_test(size=(160, 48)) as pilot:
        await until(pilot, app.model.link_up, 10, "link up")
        await pilot.press("m")
        await reply_on_screen(pilot, app, "<- marker")
        rig.tether.cut()
        await pilot.press("m")  # no reply through a cut tether: a timeout record
        await reply_on_screen(pilot, app, "<- marker(text=marker 2", timeout_s=5)
        rig.tether.restore()


def test_every_command_and_its_reply_or_timeout_goes_into_the_run_log() -> None:
    """The bench hands the station its run log (empty, hence falsy): every command and its reply,
    or a NO REPLY record when none came, is recorded there under snorkel/<id>/station/..."""
    q = _Queue()
    with SilRig() as rig:
        asyncio.run(_commands_into_run_log(rig, q))
    vid = rig.vid
    cmds = [m for t, m in q.items if t == f"snorkel/{vid}/station/cmd"]
    replies = [m for t, m in q.items if t == f"snorkel/{vid}/station/reply"]
    assert [c.WhichOneof("kind") for c in cmds] == ["marker", "marker"], q.items
    assert [r.id for r in replies] == [c.id for c in cmds]
    assert replies[0].applied and replies[0].vehicle_time_ns > 0
    assert not replies[1].applied and replies[1].vehicle_time_ns == 0 and replies[1].reason.startswith("NO REPLY")
