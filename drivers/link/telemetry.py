"""Typed publish / subscribe of the link's protobuf messages, one key per kind (keys.KINDS).

``TelemetryPublisher.put(kind, msg)`` checks that ``msg`` is the kind's class;
``TelemetrySubscriber`` decodes each sample with that class and drops (and
counts) samples that are oversized or do not decode, so garbage on any key
never reaches the application.

A *recovered* kind (``keys.KeyKind.recovered``: the events) goes through Zenoh's advanced
publisher and subscriber (``zenoh.ext``) instead: the publisher keeps its last
``RECOVERY_CACHE_SAMPLES`` samples and announces its sequence number every
``RECOVERY_HEARTBEAT_S``; a subscriber that missed samples (a tether cut past the lease closes
the link, and what was published meanwhile had no route) fetches them from that cache when the
link is back, and one that joins late fetches the cache's history. Zenoh delivers them once
each, in publication order.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Generic, TypeVar

import zenoh
import zenoh.ext as zx
from google.protobuf.message import DecodeError, Message

from drivers.errors import LinkError
from drivers.link import keys
from drivers.link.config import DEFAULT_MAX_MESSAGE_BYTES, RECOVERY_CACHE_SAMPLES, RECOVERY_HEARTBEAT_S

M = TypeVar("M", bound=Message)


def encoding_for(kind: keys.KeyKind) -> zenoh.Encoding:
    return zenoh.Encoding.APPLICATION_PROTOBUF.with_schema(kind.schema_name)


class TelemetryPublisher:
    """One declared Zenoh publisher per kind, created on first use."""

    def __init__(self, session: zenoh.Session, vehicle_id: str) -> None:
        self._session = session
        self._vehicle_id = vehicle_id
        self._pubs: dict[str, zenoh.Publisher | zx.AdvancedPublisher] = {}
        #: samples handed to Zenoh per kind. Telemetry is best effort (Zenoh's DROP: a full queue
        #: drops rather than stall the control loop), so a log compares what it holds with this
        self.published: dict[str, int] = {}

    def put(self, kind_name: str, msg: Message) -> None:
        kind = keys.kind(kind_name)
        if kind.message is None or not isinstance(msg, kind.message):
            raise LinkError(f"key {kind_name}: expected a {kind.schema_name or 'token'}, but got {type(msg).__name__}")
        pub = self._pubs.get(kind_name)
        if pub is None:
            key = keys.key(self._vehicle_id, kind_name)
            if kind.recovered:
                pub = zx.declare_advanced_publisher(
                    self._session,
                    key,
                    encoding=encoding_for(kind),
                    cache=zx.CacheConfig(RECOVERY_CACHE_SAMPLES),
                    sample_miss_detection=zx.MissDetectionConfig(
                        heartbeat=None, sporadic_heartbeat=RECOVERY_HEARTBEAT_S
                    ),
                    publisher_detection=True,
                )
            else:
                pub = self._session.declare_publisher(key, encoding=encoding_for(kind))
            self._pubs[kind_name] = pub
        pub.put(msg.SerializeToString())
        self.published[kind_name] = self.published.get(kind_name, 0) + 1

    def close(self) -> None:
        for pub in self._pubs.values():
            pub.undeclare()
        self._pubs.clear()


class TelemetrySubscriber(Generic[M]):
    """Subscribe to one kind; ``callback(msg)`` gets decoded messages only."""

    def __init__(
        self,
        session: zenoh.Session,
        vehicle_id: str,
        kind_name: str,
        callback: Callable[[M], None],
        *,
        max_payload_bytes: int = DEFAULT_MAX_MESSAGE_BYTES,
    ) -> None:
        self.kind = keys.kind(kind_name)
        if self.kind.message is None or self.kind.pattern != "pub/sub":
            raise LinkError(f"key {kind_name}: expected a pub/sub kind, but got a {self.kind.pattern} kind")
        self._cls = self.kind.message
        self._callback = callback
        self._max = max_payload_bytes
        self._lock = threading.Lock()
        self.received = 0
        self.dropped_garbage = 0
        key = keys.key(vehicle_id, kind_name)
        self._sub: zenoh.Subscriber | zx.AdvancedSubscriber
        if self.kind.recovered:
            self._sub = zx.declare_advanced_subscriber(
                session,
                key,
                self._sample,
                history=zx.HistoryConfig(detect_late_publishers=True, max_samples=RECOVERY_CACHE_SAMPLES),
                recovery=zx.RecoveryConfig(periodic_queries=None, heartbeat=True),
            )
        else:
            self._sub = session.declare_subscriber(key, self._sample)

    def _sample(self, sample: zenoh.Sample) -> None:
        data = sample.payload.to_bytes()
        msg = self._cls()
        ok = len(data) <= self._max
        if ok:
            try:
                msg.ParseFromString(data)
            except DecodeError:
                ok = False
        with self._lock:
            if not ok:
                self.dropped_garbage += 1
                return
            self.received += 1
        self._callback(msg)

    def close(self) -> None:
        self._sub.undeclare()
