"""Typed publish / subscribe of the link's protobuf messages, one key per kind (keys.KINDS).

``TelemetryPublisher.put(kind, msg)`` checks that ``msg`` is the kind's class;
``TelemetrySubscriber`` decodes each sample with that class and drops (and
counts) samples that are oversized or do not decode, so garbage on any key
never reaches the application.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Generic, TypeVar

import zenoh
from google.protobuf.message import DecodeError, Message

from drivers.errors import LinkError
from drivers.link import keys
from drivers.link.config import DEFAULT_MAX_MESSAGE_BYTES

M = TypeVar("M", bound=Message)


def encoding_for(kind: keys.KeyKind) -> zenoh.Encoding:
    return zenoh.Encoding.APPLICATION_PROTOBUF.with_schema(kind.schema_name)


class TelemetryPublisher:
    """One declared Zenoh publisher per kind, created on first use."""

    def __init__(self, session: zenoh.Session, vehicle_id: str) -> None:
        self._session = session
        self._vehicle_id = vehicle_id
        self._pubs: dict[str, zenoh.Publisher] = {}

    def put(self, kind_name: str, msg: Message) -> None:
        kind = keys.kind(kind_name)
        if kind.message is None or not isinstance(msg, kind.message):
            raise LinkError(f"key {kind_name}: expected a {kind.schema_name or 'token'}, but got {type(msg).__name__}")
        pub = self._pubs.get(kind_name)
        if pub is None:
            pub = self._session.declare_publisher(keys.key(self._vehicle_id, kind_name), encoding=encoding_for(kind))
            self._pubs[kind_name] = pub
        pub.put(msg.SerializeToString())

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
        self._sub = session.declare_subscriber(keys.key(vehicle_id, kind_name), self._sample)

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
