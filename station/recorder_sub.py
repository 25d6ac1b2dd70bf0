"""Station-side recorder: subscribes every telemetry key of a vehicle and writes them to MCAP
(drivers.recorder), never blocking the Zenoh callbacks (RecorderQueue)."""
from __future__ import annotations

import time

from drivers.link import keys
from drivers.link.telemetry import TelemetrySubscriber
from drivers.recorder import Recorder, RecorderQueue

RECORDED = ("state", "control", "thrusters", "nodes", "bus", "mode", "events", "truth")


class LinkRecorder:
    def __init__(self, session, vehicle_id: str, path: str, metadata: dict[str, dict[str, str]] | None = None):
        self.path = path
        self.queue = RecorderQueue(Recorder(path, metadata=metadata))
        self.counts: dict[str, int] = {}
        self.subs = []
        for name in RECORDED:
            try:
                kind = keys.kind(name)
            except Exception:  # noqa: BLE001 - a key family this link version lacks
                continue
            topic = keys.key(vehicle_id, name)
            self.subs.append(TelemetrySubscriber(session, vehicle_id, name, self._writer(topic, name)))
            del kind

    def _writer(self, topic: str, name: str):
        def write(msg) -> None:
            self.counts[name] = self.counts.get(name, 0) + 1
            self.queue.put(topic, msg, time.time_ns())
        return write

    def close(self) -> None:
        for s in self.subs:
            s.close()
        self.queue.close()
