"""The operator station: a Textual app over the live link (issue 5, docs/station.md).

Data flow: ``LinkClient`` (its own thread, owns the Zenoh session) posts
``TelemetryBatch`` / ``PresenceChanged`` / ``CommandDone`` ... messages; the
handlers here feed ``VehicleModel`` and nothing else.  A timer at
``redraw_hz`` (12 Hz default) copies the model's immutable views into the
widgets' reactive attributes; the widgets redraw in their ``watch_`` handlers,
and only the text that changed (reactives with ``repaint=False``, updates
without relayout: every height is fixed by station.tcss).
The plots (braille, station/widgets/plot.py, ~1 ms to build) are refreshed at ``plot_hz``
(2 Hz default; None = every redraw): building them is cheap now, but Textual's compositor
still costs ~7 ms per plot frame, so plots at 12 Hz took ~0.5 of a core (docs/station.md).
The status row (thrusters, nodes, mode, link figures) is refreshed at ``table_hz`` (4 Hz
default; None = every redraw) on its own timer, and at once when a state changes.
So the screen shows only what the vehicle sent, at a fixed rate, whatever the
telemetry rate.

The app does not know where telemetry comes from: give it a ``LinkConfig``
(it starts a ``LinkClient``), or nothing and feed ``app.model`` directly
(snapshot tests), or any object with the ``LinkClient`` methods
(``send``, ``start_recording``, ``stop_recording``, ``stop``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.reactive import reactive
from textual.widgets import Footer, Static

from drivers import proto
from drivers.link.config import LinkConfig
from drivers.nodes import FAULT_KINDS, FAULT_MEANINGS
from station.link_client import (
    CommandDone,
    CommandSent,
    LinkClient,
    LinkFailed,
    PresenceChanged,
    RecordingChanged,
    RttMeasured,
    TelemetryBatch,
    VehicleDescribed,
)
from station.model import LinkView, VehicleDescription, VehicleModel, dof_units
from station.widgets.banner import LinkBanner
from station.widgets.dialogs import ConfirmScreen, FaultScreen, HelpScreen, PickScreen, ReferenceScreen
from station.widgets.dof_panel import DofPanel
from station.widgets.event_log import EventLog
from station.widgets.link_panel import LinkPanel
from station.widgets.mode_panel import ModePanel
from station.widgets.nodes import NodesTable
from station.widgets.thrusters import ThrustersTable

#: The fault dialog's first kind: a silenced node is what an operator sees first (ok -> stale -> lost).
DEFAULT_FAULT_KIND = "silence"

HELP = """\
# Operator station keys

| key | action |
| --- | --- |
| **x** | **EMERGENCY STOP** (always works, no confirmation; the vehicle zeroes all thrust and disarms) |
| a / d | arm / disarm |
| r | re-arm after failsafe (asks for confirmation; plain arm is refused in failsafe) |
| 1 2 3 | select DOF: surge / heave / yaw (the highlighted panel) |
| c | controller of the selected DOF (PI / SM / AFSM / AFSM-AW) |
| e | edit the reference of the selected DOF (shape, amplitude, offset, frequency) |
| p | Table 10 preset |
| s / o | start a scenario / stop it |
| f | inject a fault |
| l | start / stop recording (MCAP, station side) |
| m | drop a marker into the log |
| ? | this help; q quits |

The screen shows the vehicle's state as last received, never what was asked:
every command's reply (applied, or rejected with the reason) goes to the event log.
"""


class StationApp(App[None]):
    """See the module docstring."""

    CSS_PATH = "station.tcss"
    TITLE = "snorkel-hil station"

    BINDINGS = [
        Binding("x", "estop", "E-STOP", priority=True),
        Binding("a", "arm", "arm"),
        Binding("d", "disarm", "disarm"),
        Binding("r", "rearm", "re-arm"),
        Binding("1", "select_dof('surge')", "surge", show=False),
        Binding("2", "select_dof('heave')", "heave", show=False),
        Binding("3", "select_dof('yaw')", "yaw", show=False),
        Binding("c", "controller", "controller"),
        Binding("e", "reference", "reference"),
        Binding("p", "preset", "preset"),
        Binding("s", "scenario_start", "scenario"),
        Binding("o", "scenario_stop", "stop scen.", show=False),
        Binding("f", "fault", "fault"),
        Binding("l", "record", "record"),
        Binding("m", "marker", "marker"),
        Binding("question_mark", "help", "help"),
        Binding("q", "quit", "quit"),
    ]

    selected_dof: reactive[str] = reactive("yaw")

    def __init__(
        self,
        vehicle_id: str = "demo",
        *,
        link: LinkConfig | None = None,
        client: Any = None,
        model: VehicleModel | None = None,
        redraw_hz: float = 12.0,
        log_dir: Path | str = "logs",
        plot_hz: float | None = 2.0,
        table_hz: float | None = 4.0,
        on_redraw: Callable[[StationApp], None] | None = None,
        run_log: Any = None,
    ) -> None:
        super().__init__()
        self.vehicle_id = vehicle_id
        self.model = model if model is not None else VehicleModel(vehicle_id)
        self._link_config = link
        self.client = client
        self._run_log = run_log
        self.redraw_hz = redraw_hz
        self.plot_every = 1 if plot_hz is None else max(1, round(redraw_hz / plot_hz))  # None: every redraw
        self.plot_points = 120
        self.table_hz = table_hz  # None: the status row with every redraw
        self._slow_alarms: tuple = ()
        self.log_dir = log_dir
        self.on_redraw = on_redraw
        self.redraws = 0
        self._markers = 0
        if link is not None:
            self.model.endpoint = ", ".join(link.connect)

    # ---- layout --------------------------------------------------------------------------------

    def compose(self) -> ComposeResult:
        yield Static(f" snorkel-hil station   vehicle [b]{self.vehicle_id}[/b]", id="titlebar")
        yield LinkBanner(id="banner")
        with Horizontal(id="dofs"):
            # the vehicle's DOFs (its snapshot); mounted when it describes itself, if not known yet
            d = self.model.description
            for dof in d.dofs if d is not None else ():
                yield DofPanel(dof)
        with Horizontal(id="status"):
            yield ThrustersTable(id="thrusters")
            yield NodesTable(id="nodes")
            with Vertical(id="side"):
                yield ModePanel(id="mode")
                yield LinkPanel(id="link")
        yield EventLog(id="events")
        yield Footer()

    def on_mount(self) -> None:
        self._w_panels = list(self.query(DofPanel))
        self._w_banner = self.query_one(LinkBanner)
        self._w_link = self.query_one(LinkPanel)
        self._w_mode = self.query_one(ModePanel)
        self._w_thrusters = self.query_one(ThrustersTable)
        self._w_nodes = self.query_one(NodesTable)
        self._w_events = self.query_one(EventLog)
        self.watch_selected_dof(self.selected_dof)
        if self.client is None and self._link_config is not None:
            self.client = LinkClient(
                self._link_config, self.post_message, log_dir=self.log_dir, run_log=self._run_log
            ).start()
        self.redraw_status()
        self.redraw()
        self.set_interval(1.0 / self.redraw_hz, self.redraw)
        if self.table_hz is not None:
            # The status row changes at every sample (speeds, heartbeat ages, time since telemetry) but
            # need not be read at 12 Hz: table_hz (4 Hz), on its own timer half a redraw period after
            # the redraw timer, so that it paints in its own compositor pass.  Textual repaints the
            # bounding box of all the widgets dirty in one pass: the DOF numbers alone (every redraw)
            # are a 2-line band, the DOF numbers plus the status row would be most of the screen.
            self.set_timer(0.5 / self.redraw_hz, lambda: self.set_interval(1.0 / self.table_hz, self.redraw_status))

    def on_unmount(self) -> None:
        if self.client is not None:
            self.client.stop()

    def watch_selected_dof(self, dof: str) -> None:
        for panel in getattr(self, "_w_panels", ()):
            panel.set_class(panel.dof == dof, "-selected")

    # ---- redraw (timer only, never per message) ----------------------------------------------

    def redraw(self) -> None:
        m = self.model
        plot = self.redraws % self.plot_every == 0
        for panel in self._w_panels:
            if not panel.is_mounted:  # mounted after the vehicle described its DOFs: next redraw
                continue
            view = m.dof_view(panel.dof, max_points=self.plot_points if plot else 0)
            panel.view = view
            if plot:
                panel.plot(view)
        link = m.link_view()
        self._w_banner.view = link
        if self.table_hz is None or self._status_alarms(link) != self._slow_alarms:
            self.redraw_status(link)  # a state changed (link, mode, node, saturation, fault): now
        if m.event_seq != self._w_events.seq:
            self._w_events.show(list(m.events), m.event_seq)
        self.redraws += 1
        if self.on_redraw is not None:
            self.on_redraw(self)

    def _status_alarms(self, link: LinkView) -> tuple:
        m = self.model
        mode = m.mode
        return (
            (link.up, link.present, link.ever_up, link.endpoint),
            (mode.mode, mode.reason, mode.scenario, mode.failsafe_action) if mode is not None else None,
            (m.recording, m.log_file),
            tuple((t.name, t.saturated, t.fault_bits) for t in m.thrusters.thrusters) if m.thrusters else (),
            tuple((n.name, n.state, n.bad_frames) for n in m.nodes.nodes) if m.nodes else (),
        )

    def redraw_status(self, link: LinkView | None = None) -> None:
        """The status row: thrusters, nodes, mode, link figures (own timer at ``table_hz``, see on_mount)."""
        m = self.model
        link = m.link_view() if link is None else link
        self._slow_alarms = self._status_alarms(link)
        self._w_link.view = link
        self._w_mode.view = m.mode_view()
        self._w_thrusters.rows = m.thruster_rows()
        self._w_nodes.rows = m.node_rows()

    # ---- messages from the link thread -------------------------------------------------------

    def on_telemetry_batch(self, msg: TelemetryBatch) -> None:
        for kind, pb, rx in msg.samples:
            self.model.apply(kind, pb, rx)
        self._link_edge()

    def on_presence_changed(self, msg: PresenceChanged) -> None:
        self.model.presence(msg.present)
        self._link_edge()

    def _link_edge(self) -> None:
        """The banner follows the link at once when a message brings it up or down (not at the
        next redraw); going stale, which no message announces, is the redraw's job."""
        banner = getattr(self, "_w_banner", None)
        if banner is not None and self.model.link_up() != banner.view.up:
            banner.view = self.model.link_view()

    def on_command_sent(self, msg: CommandSent) -> None:
        self.model.command_sent(msg.summary)

    def on_command_done(self, msg: CommandDone) -> None:
        if msg.reply is None:
            self.model.command_done(msg.summary, None, msg.error, None)
        else:
            self.model.command_done(msg.summary, msg.reply.applied, msg.reply.reason, msg.rtt_ms)

    def on_vehicle_described(self, msg: VehicleDescribed) -> None:
        self.model.describe(msg.description)
        shown = [p.dof for p in self._w_panels]
        if shown != list(msg.description.dofs):  # the panels are the vehicle's DOFs, in its order
            box = self.query_one("#dofs", Horizontal)
            box.remove_children()
            self._w_panels = [DofPanel(d) for d in msg.description.dofs]
            box.mount(*self._w_panels)
            if self.selected_dof not in msg.description.dofs and msg.description.dofs:
                self.selected_dof = msg.description.dofs[-1]
            self.call_after_refresh(self.watch_selected_dof, self.selected_dof)

    def _described(self, what: str) -> VehicleDescription | None:
        """The vehicle's description, or None (and one line saying why ``what`` cannot be offered)."""
        d = self.model.description
        if d is None:
            self.model.log(
                "error",
                "station",
                f"{what}: the vehicle has not described itself yet (no late-joiner snapshot received)",
            )
        return d

    def on_rtt_measured(self, msg: RttMeasured) -> None:
        self.model.set_rtt(msg.rtt_ms)

    def on_recording_changed(self, msg: RecordingChanged) -> None:
        self.model.set_recording(msg.active, msg.path, msg.error)

    def on_link_failed(self, msg: LinkFailed) -> None:
        self.model.log("error", "station", f"link failed: {msg.error}")

    # ---- commands ----------------------------------------------------------------------------------

    def send(self, cmd: proto.Command) -> None:
        if self.client is None:
            self.model.log("error", "station", f"not connected: {cmd.WhichOneof('kind')} not sent")
            return
        self.client.send(cmd)

    def action_estop(self) -> None:
        self.send(proto.Command(emergency_stop=proto.EmergencyStop()))

    def action_arm(self) -> None:
        self.send(proto.Command(arm=proto.Arm()))

    def action_disarm(self) -> None:
        self.send(proto.Command(disarm=proto.Disarm()))

    def action_rearm(self) -> None:
        def done(yes: bool | None) -> None:
            if yes:
                self.send(proto.Command(rearm=proto.Rearm()))
            else:
                self.model.log("info", "station", "re-arm cancelled")

        self.push_screen(ConfirmScreen("Re-arm the vehicle after failsafe? Thrusters will run."), done)

    def action_select_dof(self, dof: str) -> None:
        if dof not in (p.dof for p in self._w_panels):
            self.model.log("error", "station", f"the vehicle has no DOF {dof!r}")
            return
        self.selected_dof = dof

    def action_controller(self) -> None:
        dof = self.selected_dof

        def done(choice: str | None) -> None:
            if choice:
                self.send(proto.Command(select_controller=proto.SelectController(dof=dof, controller=choice)))

        d = self._described("controller")
        if d is None:
            return
        current = self.model.controller_of(dof)
        self.push_screen(
            PickScreen(f"Controller for {dof} (now {current})", [(c, c.upper()) for c in d.controllers], current), done
        )

    def action_reference(self) -> None:
        dof = self.selected_dof

        def done(ref: proto.SetReference | None) -> None:
            if ref is not None:
                self.send(proto.Command(set_reference=ref))

        d = self._described("reference")
        if d is None:
            return
        kind = self.model.reference_kind_of(dof)
        if kind not in ("position", "velocity"):  # no control telemetry yet (or an older vehicle)
            self.model.log(
                "error", "station", f"reference: the vehicle has not said what {dof}'s reference prescribes yet"
            )
            return
        unit = dof_units(dof)[0 if kind == "position" else 1]
        self.push_screen(ReferenceScreen(dof, kind, unit, d.shapes), done)

    def action_preset(self) -> None:
        d = self._described("preset")
        if d is None:
            return
        presets = {p.name: p for p in d.presets}

        def done(name: str | None) -> None:
            if name:
                self.send(proto.Command(set_reference=proto.SetReference(dof=presets[name].dof, preset=name)))

        self.push_screen(PickScreen("Table 10 preset", [(p.name, f"{p.name}: {p.label}") for p in d.presets]), done)

    def action_scenario_start(self) -> None:
        d = self._described("scenario")
        if d is None:
            return
        names = list(d.scenarios)

        def done(name: str | None) -> None:
            if name:
                self.send(proto.Command(start_scenario=proto.StartScenario(name=name)))

        self.push_screen(PickScreen("Start scenario", [(n, n) for n in names]), done)

    def action_scenario_stop(self) -> None:
        self.send(proto.Command(stop_scenario=proto.StopScenario()))

    def action_fault(self) -> None:
        """Nodes as the vehicle reports them; kinds exactly what the world accepts (drivers.nodes)."""
        nodes = [r.name for r in self.model.node_rows()]
        if not nodes and self.model.description is not None:
            nodes = [n.name for n in self.model.description.nodes]
        if not nodes:
            self.model.log("error", "station", "fault: no CAN node known yet (no nodes telemetry, no snapshot)")
            return

        def done(fault: proto.InjectFault | None) -> None:
            if fault is not None:
                self.send(proto.Command(inject_fault=fault))

        kinds = [(k, FAULT_MEANINGS[k]) for k in FAULT_KINDS]
        self.push_screen(FaultScreen(nodes, kinds, DEFAULT_FAULT_KIND), done)

    def action_record(self) -> None:
        if self.client is None:
            self.model.log("error", "station", "not connected: nothing to record")
        elif self.model.recording:
            self.client.stop_recording()
        else:
            self.client.start_recording()

    def action_marker(self) -> None:
        self._markers += 1
        text = f"marker {self._markers} at {time.strftime('%H:%M:%S', time.gmtime(self.model.wall()))}Z"
        self.send(proto.Command(marker=proto.Marker(text=text)))

    def action_help(self) -> None:
        self.push_screen(HelpScreen(HELP))
