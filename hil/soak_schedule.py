"""The soak's seeded schedule (pure: no I/O, no clock): what the scripted station, the tether and
the bus writer do, and when, over the whole run of `snorkel-hil soak` (hil/soak.py).

One command every ``1 / command_hz`` seconds (20 Hz): the due scheduled one, or a filler (a
marker, a gain set, or a bad input the vehicle must reject with nothing applied). Mixed in:

- a controller switch per DOF every 3-6 s (each DOF on its own clock);
- a reference (shape, amplitude, offset, frequency inside the DOF's limits) or a Table 10 preset
  every 6-12 s;
- a node fault every 5-9 s, cycling through every kind of drivers.nodes.FAULT_KINDS (``corrupt``
  included) on a node the kind applies to, ended by its duration or by a ``clear``;
- a tether cut every 18-28 s, alternately short (below the Zenoh lease: the link never drops, no
  failsafe may follow) and long (``failsafe_s + lease_s`` plus 0.8-2 s: the failsafe must come),
  each followed by a re-arm once the link is back (the runner retries it until it is applied);
- a disarm of 2-4 s now and then (or an emergency stop), then arm: no thrust may follow;
- a burst of malformed CAN frames every 3-7 s;
- a disarm at the end, so the scripted station leaves a disarmed vehicle (no failsafe follows).

Everything is drawn from ``random.Random(seed)``: the same seed and length give the same schedule.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from typing import Any

from drivers.nodes import FAULT_KINDS

#: Fault targets: the eight boards (hil.config.FAULT_NODES), thrusters first.
THRUSTER_NODES = ("thruster_port", "thruster_stbd", "thruster_vfwd", "thruster_vaft")
SENSOR_NODES = ("gyro", "hmr3000", "pressure", "dvl")
#: The value a fault kind takes (noise / bias in the signal's own unit, delay in s, corrupt a fraction).
FAULT_VALUES = {"noise": 0.02, "bias": 0.05, "delay": 0.3, "corrupt": 0.5}
#: Bad inputs the vehicle must reject (kind, fields, what is wrong): names, NaN, inf, out of range.
BAD_COMMANDS: tuple[tuple[str, dict[str, Any], str], ...] = (
    ("select_controller", {"dof": "roll", "controller": "pi"}, "unknown dof"),
    ("select_controller", {"dof": "yaw", "controller": "pid"}, "unknown controller"),
    ("set_reference", {"preset": "no-such-preset"}, "unknown preset"),
    ("set_reference", {"dof": "yaw", "shape": "sine", "amplitude": math.nan, "frequency_hz": 0.05}, "NaN"),
    ("set_reference", {"dof": "surge", "shape": "square", "amplitude": math.inf, "frequency_hz": 0.05}, "inf"),
    ("set_reference", {"dof": "yaw", "shape": "zigzag", "amplitude": 0.1, "frequency_hz": 0.05}, "unknown shape"),
    ("set_gain", {"dof": "yaw", "name": "Kp", "value": -1.0}, "negative gain"),
    ("set_gain", {"dof": "heave", "name": "Kd", "value": 1.0}, "unknown gain"),
    ("inject_fault", {"node": "sonar", "kind": "silence"}, "unknown node"),
    ("inject_fault", {"node": "gyro", "kind": "melt"}, "unknown fault kind"),
    ("inject_fault", {"node": "gyro", "kind": "bias", "value": math.nan}, "NaN fault value"),
    ("inject_fault", {"node": "dvl", "kind": "noise", "value": 0.1, "duration_s": -1.0}, "negative duration"),
    ("inject_fault", {"node": "gyro", "kind": "prop_dead"}, "thruster fault on a sensor"),
    ("marker", {"text": ""}, "empty marker"),
)
#: References the scripted operator sets (dof, shape, amplitude SI, offset SI, frequency Hz), inside
#: hil.operator's limits and the tank's depth band.
REFERENCES: tuple[tuple[str, str, float, float, float], ...] = (
    ("yaw", "square", 0.17, 0.0, 0.025),
    ("yaw", "sine", 0.3, 0.0, 0.05),
    ("yaw", "triangle", 0.1, 0.05, 0.03),
    ("surge", "square", 0.1, 0.0, 0.02),
    ("surge", "sine", 0.15, 0.05, 0.05),
    ("heave", "constant", 0.0, 0.0, 0.0),
)


@dataclass(frozen=True)
class Command:
    """One operator command at ``at_s``: a ``snorkel.Command`` oneof ``kind`` and its fields."""

    at_s: float
    kind: str
    fields: dict[str, Any] = field(default_factory=dict)
    #: False for a bad input the vehicle must reject; None when either answer is right (a filler
    #: that depends on the vehicle's state, e.g. a gain the active controller may not have).
    expect_applied: bool | None = None
    why: str = ""  # what the command is for (the report counts by it)


@dataclass(frozen=True)
class Cut:
    """A tether cut from ``at_s`` for ``duration_s``; ``long``: the failsafe must follow."""

    at_s: float
    duration_s: float
    long: bool

    @property
    def restore_s(self) -> float:
        return self.at_s + self.duration_s


@dataclass(frozen=True)
class BadFrames:
    """A burst of ``count`` malformed frames at ``at_s`` (hil/soak_bus.py draws them from ``seed``)."""

    at_s: float
    count: int
    seed: int


@dataclass(frozen=True)
class Schedule:
    duration_s: float
    command_hz: float
    commands: tuple[Command, ...]
    cuts: tuple[Cut, ...]
    bad_frames: tuple[BadFrames, ...]
    #: (start, end) of each disarmed window the schedule makes (an operator disarm or e-stop)
    disarmed: tuple[tuple[float, float], ...]

    def counts(self) -> dict[str, int]:
        """Scheduled items per kind (the report's "tried" column)."""
        out: dict[str, int] = {}
        for c in self.commands:
            out[c.why] = out.get(c.why, 0) + 1
        out["cut_short"] = sum(not c.long for c in self.cuts)
        out["cut_long"] = sum(c.long for c in self.cuts)
        out["bad_frame_bursts"] = len(self.bad_frames)
        out["bad_frames"] = sum(b.count for b in self.bad_frames)
        return out


def _fault_plan(rng: random.Random) -> list[tuple[str, str, float, float]]:
    """One round of every fault kind, each on a node it applies to: (node, kind, value, duration_s)."""
    plan = []
    for kind in FAULT_KINDS:
        nodes = THRUSTER_NODES if kind.startswith("prop_") else THRUSTER_NODES + SENSOR_NODES
        node = rng.choice(nodes)
        duration = 0.0 if kind == "clear" else round(rng.uniform(1.0, 4.0), 2)
        plan.append((node, kind, FAULT_VALUES.get(kind, 0.0), duration))
    rng.shuffle(plan)
    return plan


def build(
    duration_s: float,
    seed: int,
    *,
    dofs: tuple[str, ...],
    controllers: tuple[str, ...],
    presets: tuple[str, ...],
    failsafe_s: float,
    lease_s: float,
    command_hz: float = 20.0,
    start_s: float = 2.0,
    end_margin_s: float = 6.0,
) -> Schedule:
    """The schedule of a soak of ``duration_s`` seconds (times from the first control step)."""
    if not (math.isfinite(duration_s) and duration_s > start_s + end_margin_s):
        raise ValueError(f"soak duration {duration_s} s: expected more than {start_s + end_margin_s:g} s")
    rng = random.Random(seed)
    end_s = duration_s - end_margin_s
    due: list[Command] = [Command(start_s, "arm", {}, True, "arm")]
    # tether cuts first: the disarm windows and re-arms keep clear of them
    cuts: list[Cut] = []
    t, long = start_s + rng.uniform(8.0, 14.0), False
    while True:
        d = rng.uniform(0.15, 0.6 * lease_s) if not long else failsafe_s + lease_s + rng.uniform(0.8, 2.0)
        if t + d + 4.0 > end_s:
            break
        cuts.append(Cut(round(t, 3), round(d, 3), long))
        # the re-arm: due once the link is back (the runner retries it until the vehicle applies it)
        due.append(Command(round(t + d + 1.0, 3), "rearm", {}, True, "rearm_after_cut"))
        t, long = t + d + rng.uniform(18.0, 28.0), not long
    busy = [(c.at_s - 1.0, c.restore_s + 5.0) for c in cuts]

    def clear_of_cuts(a: float, b: float) -> bool:
        return all(b < lo or a > hi for lo, hi in busy)

    disarmed: list[tuple[float, float]] = []
    t = start_s + rng.uniform(15.0, 25.0)
    while t + 4.0 < end_s:
        d = rng.uniform(2.0, 4.0)
        if clear_of_cuts(t, t + d):
            stop = "emergency_stop" if rng.random() < 0.3 else "disarm"
            due.append(Command(round(t, 3), stop, {}, True, stop))
            due.append(Command(round(t + d, 3), "arm", {}, True, "arm"))
            disarmed.append((round(t, 3), round(t + d, 3)))
        t += rng.uniform(30.0, 45.0)
    for dof in dofs:  # a controller switch per DOF every few seconds
        t = start_s + rng.uniform(1.0, 3.0)
        while t < end_s:
            due.append(
                Command(
                    round(t, 3),
                    "select_controller",
                    {"dof": dof, "controller": rng.choice(controllers)},
                    True,
                    "controller",
                )
            )
            t += rng.uniform(3.0, 6.0)
    t = start_s + rng.uniform(2.0, 5.0)
    while t < end_s:
        if rng.random() < 0.4:
            fields: dict[str, Any] = {"preset": rng.choice(presets)}
            why = "preset"
        else:
            dof, shape, a, o, f = rng.choice(REFERENCES)
            fields = {"dof": dof, "shape": shape, "amplitude": a, "offset": o, "frequency_hz": f}
            why = "reference"
        due.append(Command(round(t, 3), "set_reference", fields, True, why))
        t += rng.uniform(6.0, 12.0)
    plan: list[tuple[str, str, float, float]] = []
    t = start_s + rng.uniform(3.0, 6.0)
    while t < end_s:
        if not plan:
            plan = _fault_plan(rng)
        node, kind, value, dur = plan.pop()
        fault = {"node": node, "kind": kind, "value": value, "duration_s": dur}
        due.append(Command(round(t, 3), "inject_fault", fault, True, f"fault_{kind}"))
        t += rng.uniform(5.0, 9.0)
    bursts: list[BadFrames] = []
    t = start_s + rng.uniform(1.0, 4.0)
    while t < end_s:
        bursts.append(BadFrames(round(t, 3), rng.randint(20, 80), rng.randrange(1 << 30)))
        t += rng.uniform(3.0, 7.0)
    # the operator's last command: disarm, so the scripted station may leave without a failsafe
    due.append(Command(round(end_s, 3), "disarm", {}, True, "disarm_at_end"))
    due.sort(key=lambda c: c.at_s)
    commands = _at_rate(due, rng, start_s, end_s, command_hz, dofs)
    return Schedule(duration_s, command_hz, tuple(commands), tuple(cuts), tuple(bursts), tuple(disarmed))


def _at_rate(
    due: list[Command], rng: random.Random, start_s: float, end_s: float, hz: float, dofs: tuple[str, ...]
) -> list[Command]:
    """One command per tick of 1/hz s: the next due one (in order, never dropped) or a filler."""
    out: list[Command] = []
    i, k = 0, 0
    period = 1.0 / hz
    while True:
        t = round(start_s + k * period, 3)
        if t >= end_s and i >= len(due):
            break
        k += 1
        if i < len(due) and due[i].at_s <= t:
            out.append(Command(t, due[i].kind, due[i].fields, due[i].expect_applied, due[i].why))
            i += 1
            continue
        r = rng.random()
        if r < 0.08:
            kind, fields, _what = rng.choice(BAD_COMMANDS)
            out.append(Command(t, kind, fields, False, "bad_input"))
        elif r < 0.16:
            gain = {"dof": rng.choice(dofs), "name": rng.choice(("Kp", "Ki", "lambda", "eta")), "value": 0.5}
            out.append(Command(t, "set_gain", gain, None, "gain"))
        else:
            out.append(Command(t, "marker", {"text": f"soak tick {k}"}, True, "marker"))
    return out
