"""Presence through Zenoh liveliness tokens.

The vehicle declares ``snorkel/<id>/presence/vehicle``; each station session
declares ``snorkel/<id>/presence/station/<zid>``.  ``PresenceWatcher`` watches the
other side's tokens and calls back on arrival and loss.  Loss is reported when
Zenoh undeclares the token: at once on a clean close or a reset link, and after
the transport lease (``LinkConfig.lease_ms``, 500 ms) on a silent cut, so
within 1 s in every case.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Literal

import zenoh

from drivers.link import keys

Side = Literal["vehicle", "station"]
#: on_change(key, present, monotonic_time_s)
PresenceCallback = Callable[[str, bool, float], None]


def declare_presence(session: zenoh.Session, vehicle_id: str, side: Side) -> zenoh.LivelinessToken:
    """Declare this session's token; undeclare it (or close the session) to leave."""
    if side == "vehicle":
        key = keys.key(vehicle_id, "presence/vehicle")
    else:
        key = keys.station_presence_key(vehicle_id, str(session.zid()))
    return session.liveliness().declare_token(key)


class PresenceWatcher:
    """Tracks the other side's liveliness tokens.

    ``watch`` is "vehicle" (a station watching its vehicle) or "station" (the
    vehicle watching any station).  ``present`` is true while at least one token
    is alive.  The callback runs on a Zenoh thread; keep it short.
    """

    def __init__(
        self,
        session: zenoh.Session,
        vehicle_id: str,
        watch: Side,
        on_change: PresenceCallback | None = None,
    ) -> None:
        base = keys.key(vehicle_id, f"presence/{watch}")
        self._expr = base if watch == "vehicle" else f"{base}/*"
        self._on_change = on_change
        self._lock = threading.Lock()
        self._alive: set[str] = set()
        self._changed = threading.Condition(self._lock)
        self.last_change_s: float | None = None
        self._sub = session.liveliness().declare_subscriber(self._expr, self._sample, history=True)

    def _sample(self, sample: zenoh.Sample) -> None:
        now = time.monotonic()
        key = str(sample.key_expr)
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._alive.add(key)
                present = True
            else:
                self._alive.discard(key)
                present = False
            self.last_change_s = now
            self._changed.notify_all()
        if self._on_change is not None:
            self._on_change(key, present, now)

    @property
    def present(self) -> bool:
        with self._lock:
            return bool(self._alive)

    @property
    def alive(self) -> frozenset[str]:
        with self._lock:
            return frozenset(self._alive)

    def wait(self, present: bool, timeout_s: float) -> bool:
        """Block until ``present`` holds (or the timeout); returns whether it holds."""
        with self._lock:
            return self._changed.wait_for(lambda: bool(self._alive) == present, timeout_s)

    def close(self) -> None:
        self._sub.undeclare()

    def __enter__(self) -> PresenceWatcher:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
