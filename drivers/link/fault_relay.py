"""Operator faults passed on from the vehicle to the world: a query on ``snorkel/<id>/world/fault``.

The vehicle validates the station's ``InjectFault`` and asks the world with ``forward_fault``;
the world answers from ``FaultRelayServer``, whose ``apply(msg) -> (applied, reason)`` callback is
the world's own (the bench passes its fault applier; this module knows no world).  The reply is a
``CommandReply``; no reply within the timeout -> ``(False, "world did not answer ...")``.
Bench only: the real vehicle has no world to ask.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import zenoh
from google.protobuf.message import DecodeError

from drivers.link import keys
from drivers.proto import CommandReply, InjectFault

Apply = Callable[[InjectFault], "tuple[bool, str]"]

_FAULT_ENCODING = zenoh.Encoding.APPLICATION_PROTOBUF.with_schema(InjectFault.DESCRIPTOR.full_name)
_REPLY_ENCODING = zenoh.Encoding.APPLICATION_PROTOBUF.with_schema(CommandReply.DESCRIPTOR.full_name)
MAX_FAULT_BYTES = 1024


class FaultRelayServer:
    """World side: a queryable that applies each InjectFault and replies applied/rejected."""

    def __init__(self, session: zenoh.Session, vehicle_id: str, apply: Apply) -> None:
        self._apply = apply
        self._lock = threading.Lock()
        self.applied = 0
        self.rejected = 0
        self.key = keys.key(vehicle_id, "world/fault")
        self._q = session.declare_queryable(self.key, self._on_query, complete=True)

    def _on_query(self, query: zenoh.Query) -> None:
        data = b"" if query.payload is None else query.payload.to_bytes()
        msg = InjectFault()
        try:
            if not data or len(data) > MAX_FAULT_BYTES:
                raise DecodeError(f"{len(data)} bytes")
            msg.ParseFromString(data)
        except DecodeError as err:
            ok, reason = False, f"malformed fault: expected a snorkel.InjectFault ({err})"
        else:
            try:
                ok, reason = self._apply(msg)
            except Exception as err:  # noqa: BLE001 - the vehicle gets the reason
                ok, reason = False, f"world failed to apply the fault: {err}"
        with self._lock:
            if ok:
                self.applied += 1
            else:
                self.rejected += 1
        query.reply(
            self.key, CommandReply(applied=bool(ok), reason=str(reason)).SerializeToString(), encoding=_REPLY_ENCODING
        )

    def close(self) -> None:
        self._q.undeclare()


def forward_fault(
    session: zenoh.Session, vehicle_id: str, msg: InjectFault, timeout_s: float = 1.0
) -> tuple[bool, str]:
    """Vehicle side: ask the world to apply ``msg``; (applied, reason) from the world's reply."""
    replies = session.get(
        keys.key(vehicle_id, "world/fault"),
        payload=msg.SerializeToString(),
        encoding=_FAULT_ENCODING,
        timeout=timeout_s,
        target=zenoh.QueryTarget.ALL_COMPLETE,
    )
    for reply in replies:
        sample = reply.ok
        if sample is None:
            continue
        out = CommandReply()
        try:
            out.ParseFromString(sample.payload.to_bytes())
        except DecodeError:
            return False, "world sent an undecodable reply"
        return out.applied, ("world: " + out.reason)
    return False, f"world did not answer within {timeout_s:g} s (is the world on the link?)"


class WorldFaultLink:
    """The world process's bench-side session for operator faults (``snorkel-hil world
    --vehicle-id ID --fault-connect <the vehicle's --link-listen>``): ``attach(apply)`` declares the
    queryable that answers every fault with ``apply(msg) -> (applied, reason)``."""

    def __init__(self, vehicle_id: str, connect: str, security=None) -> None:
        from drivers.link.config import LinkConfig, open_session

        self.vehicle_id = vehicle_id
        # security: BenchSecrets.world() (user world: the vehicle's ACL allows it world/fault only)
        self.session = open_session(LinkConfig("station", vehicle_id, connect=(connect,), security=security))
        self.server: FaultRelayServer | None = None

    def attach(self, apply: Apply) -> None:
        """Start answering faults with ``apply`` (called on Zenoh's thread, so it must be thread-safe)."""
        self.server = FaultRelayServer(self.session, self.vehicle_id, apply)

    def counts(self) -> dict[str, int]:
        s = self.server
        return {"applied": s.applied if s else 0, "rejected": s.rejected if s else 0}

    def close(self) -> None:
        try:
            if self.server is not None:
                self.server.close()
        finally:
            self.session.close()
