"""What the tether does to the traffic, as a pure model: latency, jitter, loss, bandwidth, schedules.

No sockets, no event loop, no clock of its own: the relay (drivers/link/tether.py) asks this
model, per chunk (TCP) or datagram (UDP) and with the loop's time in seconds, when to release it
or whether to drop it.  All randomness comes from one seeded ``random.Random``, so a seed gives
the same decisions for the same traffic.

- latency and jitter: a chunk is released ``latency_ms +/- jitter_ms`` after it arrived; on TCP
  order is kept, as TCP would (a chunk never overtakes the one before).
- bandwidth cap: each direction is serialised at ``bandwidth_kbit_s``.
- loss: on UDP a datagram is dropped with probability ``loss``; on TCP (which cannot lose bytes)
  a chunk stalls its direction for ``stall_ms`` with probability ``loss``, and
  ``reset_rate_hz`` resets connections at random (Poisson).
- schedules: ``(t_s, action)`` pairs, action one of :data:`SCHEDULE_ACTIONS`, run from start.
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterable
from dataclasses import dataclass, replace

from drivers.errors import ConfigError

SCHEDULE_ACTIONS = ("cut", "cut reset", "restore")


@dataclass(frozen=True)
class Impairment:
    """The tether's settings (see the module docstring); validated on construction."""

    latency_ms: float = 0.0
    jitter_ms: float = 0.0
    bandwidth_kbit_s: float | None = None
    loss: float = 0.0
    stall_ms: float = 200.0
    reset_rate_hz: float = 0.0

    def __post_init__(self) -> None:
        checks = [
            ("latency_ms", self.latency_ms, 0.0, 60_000.0),
            ("jitter_ms", self.jitter_ms, 0.0, 60_000.0),
            ("loss", self.loss, 0.0, 1.0),
            ("stall_ms", self.stall_ms, 0.0, 60_000.0),
            ("reset_rate_hz", self.reset_rate_hz, 0.0, 100.0),
        ]
        if self.bandwidth_kbit_s is not None:
            checks.append(("bandwidth_kbit_s", self.bandwidth_kbit_s, 1.0, 10_000_000.0))
        for name, value, lo, hi in checks:
            if not lo <= value <= hi:
                raise ConfigError(f"tether {name}: expected {lo:g}..{hi:g}, but got {value!r}")

    def with_assignments(self, assignments: Iterable[str]) -> Impairment:
        """A copy with ``key=value`` assignments applied (``none`` or empty clears an optional key)."""
        fields = sorted(self.__dataclass_fields__)
        changes: dict[str, float | None] = {}
        for a in assignments:
            name, eq, value = a.partition("=")
            if not eq or name not in fields:
                raise ConfigError(f"tether control: expected key=value with key in {fields}, but got {a!r}")
            try:
                changes[name] = None if value in ("", "none") else float(value)
            except ValueError:
                raise ConfigError(f"tether control: {name}: expected a number or none, but got {value!r}") from None
        return replace(self, **changes)  # type: ignore[arg-type]


def check_schedule(schedule: Iterable[tuple[float, str]]) -> list[tuple[float, str]]:
    """The schedule sorted by time; every action one of SCHEDULE_ACTIONS and every time >= 0."""
    out = sorted(schedule)
    for t_s, action in out:
        if action not in SCHEDULE_ACTIONS or not (math.isfinite(t_s) and t_s >= 0):
            raise ConfigError(
                f"tether schedule: expected (t_s >= 0, {'|'.join(SCHEDULE_ACTIONS)}), but got ({t_s!r}, {action!r})"
            )
    return out


def parse_schedule(text: str) -> list[tuple[float, str]]:
    """``"5:cut,8:restore"`` -> ``[(5.0, "cut"), (8.0, "restore")]`` (the ``--schedule`` option)."""
    out: list[tuple[float, str]] = []
    for item in filter(None, (s.strip() for s in text.split(","))):
        t, sep, action = item.partition(":")
        try:
            t_s = float(t)
        except ValueError:
            t_s = -1.0
        if not sep or not (math.isfinite(t_s) and t_s >= 0) or action not in SCHEDULE_ACTIONS:
            raise ConfigError(
                f"--schedule: expected T_S:cut|cut reset|restore with a finite T_S >= 0, but got {item!r}"
            )
        out.append((t_s, action))
    return out


class ImpairmentModel:
    """The per-chunk decisions of one tether: one seeded RNG, the current Impairment."""

    def __init__(self, impairment: Impairment, seed: int | None = None) -> None:
        self.impairment = impairment
        self._rng = random.Random(seed)

    def delay_s(self) -> float:
        """Latency plus uniform jitter for one chunk, never negative [s]."""
        imp = self.impairment
        d = imp.latency_ms
        if imp.jitter_ms:
            d += self._rng.uniform(-imp.jitter_ms, imp.jitter_ms)
        return max(0.0, d) / 1000.0

    def tx_time_s(self, nbytes: int) -> float:
        """Time to serialise ``nbytes`` at the bandwidth cap [s] (0 without a cap)."""
        bw = self.impairment.bandwidth_kbit_s
        return 0.0 if not bw else nbytes * 8.0 / (bw * 1000.0)

    def lost(self) -> bool:
        """Whether this chunk or datagram is hit by loss (draws from the RNG only when loss > 0)."""
        loss = self.impairment.loss
        return bool(loss) and self._rng.random() < loss

    def chunk_release_s(self, now_s: float, last_release_s: float, nbytes: int) -> tuple[float, bool]:
        """TCP: (release time [s], stalled) of a chunk read at ``now_s``; never before the last one."""
        release = max(now_s + self.delay_s(), last_release_s)
        stalled = self.lost()
        if stalled:
            release += self.impairment.stall_ms / 1000.0
        return release + self.tx_time_s(nbytes), stalled

    def datagram_release_s(self, now_s: float, last_release_s: float, nbytes: int) -> float:
        """UDP: release time [s] of a datagram that was not lost; serialised behind the last
        one only under a bandwidth cap."""
        release = now_s + self.delay_s()
        tx = self.tx_time_s(nbytes)
        return max(release, last_release_s) + tx if tx else release

    def next_reset_in_s(self) -> float | None:
        """TCP: seconds to the next random connection reset (Poisson), None when resets are off."""
        rate = self.impairment.reset_rate_hz
        return None if rate <= 0 else self._rng.expovariate(rate)
