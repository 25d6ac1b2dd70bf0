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

    def __bool__(self) -> bool:
        return bool(self.actions)

    def due(self, t_s: float) -> list[FaultAction]:
        """Actions with time <= t_s not returned before (call once per control instant, increasing t)."""
        out = []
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
