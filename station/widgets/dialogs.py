"""Modal screens: confirmation, pick-one lists, the reference editor, fault injection and help."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Grid, Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, Input, Label, Markdown, OptionList, Select
from textual.widgets.option_list import Option

from drivers import proto
from station.model import from_display

_FLOAT = r"[0-9.eE+-]*"


class ConfirmScreen(ModalScreen[bool]):
    """Yes / no; ``y`` or Enter on Yes confirms, ``n`` / Escape cancels."""

    BINDINGS = [Binding("y", "answer(True)", "yes"), Binding("n,escape", "answer(False)", "no")]

    def __init__(self, question: str) -> None:
        super().__init__(classes="dialog-screen")
        self.question = question

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog"):
            yield Label(self.question, classes="dialog-title")
            with Horizontal(classes="dialog-buttons"):
                yield Button("Yes (y)", variant="warning", id="yes")
                yield Button("No (n)", variant="primary", id="no")

    def on_button_pressed(self, event: Button.Pressed) -> None:
        self.dismiss(event.button.id == "yes")

    def action_answer(self, yes: bool) -> None:
        self.dismiss(yes)


class PickScreen(ModalScreen["str | None"]):
    """Pick one of ``choices`` (id, label) with the arrows and Enter; Escape cancels."""

    BINDINGS = [Binding("escape", "cancel", "cancel")]

    def __init__(self, title: str, choices: list[tuple[str, str]], highlighted: str | None = None) -> None:
        super().__init__(classes="dialog-screen")
        self.title_text = title
        self.choices = choices
        self.initial = highlighted

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog"):
            yield Label(self.title_text, classes="dialog-title")
            yield OptionList(*(Option(label, id=cid) for cid, label in self.choices), id="pick")

    def on_mount(self) -> None:
        ol = self.query_one(OptionList)
        ids = [c for c, _ in self.choices]
        if self.initial in ids:
            ol.highlighted = ids.index(self.initial)
        ol.focus()

    def on_option_list_option_selected(self, event: OptionList.OptionSelected) -> None:
        self.dismiss(event.option.id)

    def action_cancel(self) -> None:
        self.dismiss(None)


class ReferenceScreen(ModalScreen["proto.SetReference | None"]):
    """Edit one DOF's reference: shape, amplitude, offset (display units: deg for yaw), frequency.
    ``kind``: what the DOF's reference prescribes, as the vehicle said in its telemetry ("position"
    or "velocity"); the vehicle keeps it, so amplitude and offset are in that quantity (``unit``)."""

    BINDINGS = [Binding("escape", "cancel", "cancel")]

    def __init__(self, dof: str, kind: str, unit: str, shapes: tuple[str, ...] | list[str]) -> None:
        super().__init__(classes="dialog-screen")
        self.dof = dof
        self.kind = kind
        self.unit = unit
        self.shapes = list(shapes)  # the vehicle's (its snapshot), never a station copy

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog"):
            yield Label(f"Reference for {self.dof} ({self.kind}, {self.unit})", classes="dialog-title")
            with Grid(classes="form"):
                yield Label("shape")
                yield Select(
                    [(s, s) for s in self.shapes],
                    value="square" if "square" in self.shapes else self.shapes[0],
                    allow_blank=False,
                    id="shape",
                )
                yield Label(f"amplitude {self.unit}")
                yield Input("0", restrict=_FLOAT, id="amplitude")
                yield Label(f"offset {self.unit}")
                yield Input("0", restrict=_FLOAT, id="offset")
                yield Label("frequency Hz")
                yield Input("0.025", restrict=_FLOAT, id="frequency")
            yield Label("", id="form-error")
            with Horizontal(classes="dialog-buttons"):
                yield Button("Send", variant="primary", id="send")
                yield Button("Cancel", id="cancel")

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "cancel":
            self.dismiss(None)
            return
        self.submit()

    def on_input_submitted(self, _event: Input.Submitted) -> None:
        self.submit()

    def submit(self) -> None:
        try:
            vals = {k: float(self.query_one(f"#{k}", Input).value or "0") for k in ("amplitude", "offset", "frequency")}
        except ValueError as err:
            self.query_one("#form-error", Label).update(f"not a number: {err}")
            return
        shape = str(self.query_one("#shape", Select).value)
        self.dismiss(
            proto.SetReference(
                dof=self.dof,
                shape=shape,
                amplitude=from_display(self.dof, vals["amplitude"]),
                offset=from_display(self.dof, vals["offset"]),
                frequency_hz=vals["frequency"],
            )
        )

    def action_cancel(self) -> None:
        self.dismiss(None)


class FaultScreen(ModalScreen["proto.InjectFault | None"]):
    """Inject a fault into one node: kind (each with its one-line meaning), value, duration.

    ``kinds``: (kind, meaning) pairs, exactly the kinds the world accepts (drivers.nodes)."""

    BINDINGS = [Binding("escape", "cancel", "cancel")]

    def __init__(self, nodes: list[str], kinds: list[tuple[str, str]], default_kind: str | None = None) -> None:
        super().__init__(classes="dialog-screen")
        self.nodes = nodes
        self.kinds = kinds
        ids = [k for k, _ in kinds]
        self.default_kind = default_kind if default_kind in ids else ids[0]

    def meaning(self, kind: str) -> str:
        return dict(self.kinds).get(kind, "")

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog"):
            yield Label("Inject a fault", classes="dialog-title")
            with Grid(classes="form"):
                yield Label("node")
                yield Select([(n, n) for n in self.nodes], value=self.nodes[0], allow_blank=False, id="node")
                yield Label("kind")
                yield Select([(k, k) for k, _ in self.kinds], value=self.default_kind, allow_blank=False, id="kind")
                yield Label("value")
                yield Input("0", restrict=_FLOAT, id="value")
                yield Label("duration s")
                yield Input("5", restrict=_FLOAT, id="duration")
            yield Label(self.meaning(self.default_kind), id="fault-meaning")
            with Horizontal(classes="dialog-buttons"):
                yield Button("Inject", variant="error", id="send")
                yield Button("Cancel", id="cancel")

    def on_select_changed(self, event: Select.Changed) -> None:
        if event.select.id == "kind":
            self.query_one("#fault-meaning", Label).update(self.meaning(str(event.value)))

    def on_mount(self) -> None:
        self.query_one("#send", Button).focus()  # f then Enter injects the default

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "cancel":
            self.dismiss(None)
            return
        self.submit()

    def on_input_submitted(self, _event: Input.Submitted) -> None:
        self.submit()

    def submit(self) -> None:
        try:
            value = float(self.query_one("#value", Input).value or "0")
            duration = float(self.query_one("#duration", Input).value or "0")
        except ValueError as err:
            self.query_one("#fault-meaning", Label).update(f"not a number: {err}")
            return
        self.dismiss(
            proto.InjectFault(
                node=str(self.query_one("#node", Select).value),
                kind=str(self.query_one("#kind", Select).value),
                value=value,
                duration_s=duration,
            )
        )

    def action_cancel(self) -> None:
        self.dismiss(None)


class HelpScreen(ModalScreen[None]):
    BINDINGS = [Binding("escape,question_mark,q", "close", "close")]

    def __init__(self, text: str) -> None:
        super().__init__(classes="dialog-screen")
        self.text = text

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog help"):
            yield Markdown(self.text)

    def action_close(self) -> None:
        self.dismiss(None)
