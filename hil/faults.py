"""Fault schedule: node faults a scenario (or `snorkel-hil world --fault`) injects at control instants.

A schedule is a list of hil.config.FaultSpec. At every control instant t_k = k * period the world
asks `due(t_k)` for what starts or ends there, *before* it samples that instant's frames: a fault
with at_s = 5.0 affects the frames stamped 5.0 on, and one with duration_s = 2.0 is undone at the
instant 7.0 (the frames stamped 7.0 are clean again). Times are simulated time, so lockstep runs
are deterministic; a time between two instants takes effect at the next one.

Ending a fault undoes only that kind on that node (`undo`), so overlapping faults of different
kinds on one node end independently; the kind `clear` resets every fault of the node.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

from drivers.nodes import FAULT_KINDS, NodeFaults
from hil.config import FaultSpec
from hil.errors import ConfigError

EPS = 1e-9


def undo(faults: NodeFaults, kind: str) -> None:
    """Undo one fault kind on a node (the inverse of NodeFaults.apply for that kind)."""
    if kind == "clear":
        return
    if kind not in FAULT_KINDS:
        raise ValueError(f"unknown fault kind '{kind}' (expected one of {', '.join(FAULT_KINDS)})")
    attr = {"noise": "extra_noise_std", "bias": "bias", "delay": "delay_s"}.get(kind, kind)
    setattr(faults, attr, type(getattr(NodeFaults(), attr))(getattr(NodeFaults(), attr)))


@dataclass(frozen=True)
class FaultAction:
    t_s: float
    node: str
    kind: str
    value: float
    start: bool  # True: apply; False: undo (duration ended)


class FaultSchedule:
    """Start and end actions of a list of FaultSpec, in time order (stable for equal times)."""

    def __init__(self, specs: tuple[FaultSpec, ...] | list[FaultSpec] = ()):
        acts: list[tuple[float, int, FaultAction]] = []
        for i, f in enumerate(specs):
            acts.append((f.at_s, 2 * i + 1, FaultAction(f.at_s, f.node, f.kind, f.value, True)))
            if f.duration_s is not None:
                end = f.at_s + f.duration_s
                # ends sort before starts at the same instant, so back-to-back faults of one kind chain
                acts.append((end, 2 * i, FaultAction(end, f.node, f.kind, f.value, False)))
        acts.sort(key=lambda a: (a[0], a[1] % 2, a[1]))
        self.actions = [a for _, _, a in acts]
        self._next = 0
        self.log: list[FaultAction] = []
        # faults commanded while running (apply_fault_command), taken at the next instant by due()
        self._lock = threading.Lock()
        self._pending: list[tuple[FaultSpec, threading.Event]] = []

    def __bool__(self) -> bool:
        return bool(self.actions) or bool(self._pending)

    def submit(self, spec: FaultSpec) -> threading.Event:
        """Queue a fault (at_s ignored) to start at the next control instant; thread-safe.
        The event is set once due() has returned its start action (i.e. the world applied it)."""
        done = threading.Event()
        with self._lock:
            self._pending.append((spec, done))
        return done

    def _take_pending(self, t_s: float) -> list[FaultAction]:
        with self._lock:
            pending, self._pending = self._pending, []
        out = []
        for spec, done in pending:
            out.append(FaultAction(t_s, spec.node, spec.kind, spec.value, True))
            if spec.duration_s is not None:
                end = FaultAction(t_s + spec.duration_s, spec.node, spec.kind, spec.value, False)
                i = self._next
                while i < len(self.actions) and self.actions[i].t_s <= end.t_s:
                    i += 1
                self.actions.insert(i, end)
            done.set()
        return out

    def due(self, t_s: float) -> list[FaultAction]:
        """Actions with time <= t_s not returned before (call once per control instant, increasing t)."""
        out = self._take_pending(t_s) if self._pending else []
        while self._next < len(self.actions) and self.actions[self._next].t_s <= t_s + EPS:
            out.append(self.actions[self._next])
            self._next += 1
        self.log += out
        return out


def parse_fault(text: str) -> FaultSpec:
    """`AT:NODE:KIND[:VALUE[:DURATION]]` (the world's --fault option), e.g. `5:gyro:silence::2`,
    `10:pressure:bias:0.5:3`, `12:thruster_port:prop_dead`."""
    parts = text.split(":")
    if not 3 <= len(parts) <= 5:
        raise ConfigError(f"--fault {text!r}: expected AT:NODE:KIND[:VALUE[:DURATION]]")
    try:
        at = float(parts[0])
        value = float(parts[3]) if len(parts) > 3 and parts[3] != "" else 0.0
        dur = float(parts[4]) if len(parts) > 4 and parts[4] != "" else None
    except ValueError as err:
        raise ConfigError(f"--fault {text!r}: AT, VALUE and DURATION must be numbers ({err})") from None
    try:
        return FaultSpec(at_s=at, node=parts[1], kind=parts[2], value=value, duration_s=dur)
    except ValueError as err:  # pydantic ValidationError is a ValueError
        msg = "; ".join(e["msg"] for e in getattr(err, "errors", lambda: [])()) or str(err)
        raise ConfigError(f"--fault {text!r}: {msg}") from None


def fault_command_spec(node: str, kind: str, value: float, duration_s: float) -> FaultSpec:
    """Validate an operator's InjectFault (node one of the 8 boards, kind one of FAULT_KINDS, value
    finite, duration_s >= 0 with 0 = until cleared); raises ValueError with the reason."""
    from hil.config import FAULT_NODES

    if node not in FAULT_NODES:
        raise ValueError(f"unknown node '{node}' (expected one of {', '.join(FAULT_NODES)})")
    if kind not in FAULT_KINDS:
        raise ValueError(f"unknown fault kind '{kind}' (expected one of {', '.join(FAULT_KINDS)})")
    if not math.isfinite(value):
        raise ValueError(f"fault value {value} is not finite")
    if not (math.isfinite(duration_s) and duration_s >= 0.0):
        raise ValueError(f"fault duration_s {duration_s} must be finite and >= 0 (0: until cleared)")
    try:
        return FaultSpec(at_s=0.0, node=node, kind=kind, value=value, duration_s=duration_s or None)
    except ValueError as err:  # pydantic ValidationError: take its message
        errs = getattr(err, "errors", None)
        msg = "; ".join(str(e["msg"]).removeprefix("Value error, ") for e in errs()) if errs else str(err)
        raise ValueError(msg) from None


def apply_fault_command(world, msg, wait_s: float | None = None) -> tuple[bool, str]:
    """The world's side of an operator InjectFault (``msg`` has node, kind, value, duration_s).

    Validates, then hands the fault to ``world.faults`` so the world's own loop applies it at its
    next control instant (before that instant's samples), and ends it after duration_s.  With
    ``wait_s`` (a caller on another thread, e.g. the world's Zenoh queryable) it waits that long
    for the loop to take it: (True, ...) only when applied.  With ``wait_s=None`` (the caller is the
    world's own thread) it applies at once.  Rejected: (False, reason), nothing changed."""
    try:
        spec = fault_command_spec(msg.node, msg.kind, float(msg.value), float(msg.duration_s))
    except (ValueError, TypeError) as err:
        return False, str(err)
    what = (
        f"{spec.kind} on {spec.node}"
        + (f" = {spec.value:g}" if spec.value else "")
        + (f" for {spec.duration_s:g} s" if spec.duration_s else "")
    )
    done = world.faults.submit(spec)
    if wait_s is None:
        t = world.t_s
        for a in world.faults.due(t):
            if a.start:
                world.inject(a.node, a.kind, a.value)
            else:
                world.clear_fault(a.node, a.kind)
        return True, f"applied at t={t:.3f} s: {what}"
    if not done.wait(wait_s):
        with world.faults._lock:  # not taken: withdraw it, so nothing changes
            world.faults._pending = [p for p in world.faults._pending if p[1] is not done]
        if not done.is_set():
            return False, f"world did not apply the fault within {wait_s:g} s (not stepping)"
    return True, f"applied by the world: {what}"
