"""Station-side recorder: subscribes every telemetry key of a vehicle and writes them to MCAP
(drivers.recorder), never blocking the Zenoh callbacks (RecorderQueue).

Log time = when the sample arrived here; publish time = the message's own ``stamp_ns`` (when
the sender built it). ``kinds`` are subscribed at once; :meth:`add` subscribes one more later
(hil.run_log subscribes the truth last: the world waits for that subscriber before it starts).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

from drivers.errors import LogError
from drivers.link import keys
from drivers.link.telemetry import TelemetrySubscriber
from drivers.recorder import Recorder, RecorderQueue

RECORDED = ("state", "control", "thrusters", "nodes", "bus", "mode", "events", "truth", "can")


class LinkRecorder:
    def __init__(
        self,
        session,
        vehicle_id: str,
        path: str,
        metadata: dict[str, dict[str, str]] | None = None,
        kinds: Iterable[str] = RECORDED,
        on_error: Callable[[LogError], None] | None = None,
    ):
        self.path = path
        self.session = session
        self.vehicle_id = vehicle_id
        self.queue = RecorderQueue(Recorder(path, metadata=metadata, on_error=on_error))
        self.counts: dict[str, int] = {}
        self.subs = []
        for name in kinds:
            self.add(name)

    def add(self, name: str) -> None:
        """Subscribe one more kind (a key family this link version lacks is skipped)."""
        try:
            keys.kind(name)
        except Exception:  # noqa: BLE001
            return
        topic = keys.key(self.vehicle_id, name)
        self.subs.append(TelemetrySubscriber(self.session, self.vehicle_id, name, self._writer(topic, name)))

    def _writer(self, topic: str, name: str):
        def write(msg) -> None:
            self.counts[name] = self.counts.get(name, 0) + 1
            self.queue.put(topic, msg, time.time_ns(), getattr(msg, "stamp_ns", 0) or None)

        return write

    def close(self) -> None:
        for s in self.subs:
            s.close()
        self.queue.close()
