"""Command / reply protocol over a Zenoh query on ``snorkel/<id>/cmd``.

The station sends a ``Command`` as the payload of a query; the vehicle's
``CommandServer`` answers every query it receives with exactly one
``CommandReply`` (applied, or rejected with a reason).  Commands are idempotent
by ``Command.id``: a retried id gets the stored first reply (``duplicate`` set)
and is not applied again.  Malformed, oversized or unknown payloads are rejected
with a reason and counted; validation and application belong to the vehicle's
``handle(cmd) -> (applied, reason)``, which must change nothing when it rejects.
"""

from __future__ import annotations

import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

import zenoh
from google.protobuf.message import DecodeError

from drivers.errors import LinkError
from drivers.link import keys
from drivers.proto import Command, CommandReply

Handler = Callable[[Command], "tuple[bool, str]"]

#: The largest command payload accepted (bytes); the biggest real one is ~100 B.
MAX_COMMAND_BYTES = 1024
#: How many replies are kept for retried ids (as their wire bytes, ~0.3 kB each with the key;
#: a kept upb message costs ~1 kB, which made this history a soak's largest by-design growth).
REPLY_HISTORY = 4096

REPLY_ENCODING = zenoh.Encoding.APPLICATION_PROTOBUF.with_schema(CommandReply.DESCRIPTOR.full_name)
COMMAND_ENCODING = zenoh.Encoding.APPLICATION_PROTOBUF.with_schema(Command.DESCRIPTOR.full_name)


@dataclass
class CommandStats:
    received: int = 0
    applied: int = 0
    rejected: int = 0
    duplicates: int = 0
    dropped_garbage: int = 0  # empty, oversized, undecodable or kind-less payloads
    handler_errors: int = 0


def new_command_id() -> str:
    return uuid.uuid4().hex


def command_kind(cmd: Command) -> str:
    """The oneof member set in ``cmd`` ('' if none)."""
    return cmd.WhichOneof("kind") or ""


class CommandServer:
    """Vehicle side: a queryable on ``snorkel/<id>/cmd`` that delegates to ``handle``.

    ``handle`` runs on a Zenoh thread, one command at a time.  If it raises, the
    command is rejected with the error as reason, the failure is kept, and
    ``check()`` re-raises it as LinkError for the supervising process.
    """

    def __init__(
        self,
        session: zenoh.Session,
        vehicle_id: str,
        handle: Handler,
        *,
        max_payload_bytes: int = MAX_COMMAND_BYTES,
        history: int = REPLY_HISTORY,
        clock_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        self._handle = handle
        self._max = max_payload_bytes
        self._history = history
        self._clock_ns = clock_ns
        self._lock = threading.Lock()
        self._replies: OrderedDict[str, bytes] = OrderedDict()
        self._failure: BaseException | None = None
        self.stats = CommandStats()
        self.key = keys.key(vehicle_id, "cmd")
        self._queryable = session.declare_queryable(self.key, self._on_query, complete=True)

    def _on_query(self, query: zenoh.Query) -> None:
        reply = self.process(None if query.payload is None else query.payload.to_bytes())
        query.reply(self.key, reply.SerializeToString(), encoding=REPLY_ENCODING)

    def process(self, payload: bytes | None) -> CommandReply:
        """Decode, deduplicate and apply one command payload; returns the reply to send."""
        with self._lock:
            self.stats.received += 1
            now = self._clock_ns()
            if not payload:
                return self._garbage("", "empty payload: expected a snorkel.Command", now)
            if len(payload) > self._max:
                return self._garbage("", f"payload of {len(payload)} bytes exceeds the {self._max}-byte limit", now)
            cmd = Command()
            try:
                cmd.ParseFromString(payload)
            except DecodeError as err:
                return self._garbage("", f"malformed payload: not a snorkel.Command ({err})", now)
            if not cmd.id:
                return self._garbage("", "command without id: expected a non-empty Command.id", now)
            first = self._replies.get(cmd.id)
            if first is not None:
                self.stats.duplicates += 1
                dup = CommandReply.FromString(first)
                dup.duplicate = True
                return dup
            kind = command_kind(cmd)
            if not kind:
                kinds = ", ".join(f.name for f in Command.DESCRIPTOR.oneofs_by_name["kind"].fields)
                reply = self._garbage(cmd.id, "unknown command kind: expected one of " + kinds, now)
            else:
                try:
                    applied, reason = self._handle(cmd)
                except Exception as err:  # surfaced through check(); the station gets the reason
                    self.stats.handler_errors += 1
                    if self._failure is None:
                        self._failure = err
                    applied, reason = False, f"internal error in {kind}: {err}"
                reply = CommandReply(id=cmd.id, applied=bool(applied), reason=str(reason), vehicle_time_ns=now)
                if applied:
                    self.stats.applied += 1
                else:
                    self.stats.rejected += 1
            self._remember(cmd.id, reply)
            return reply

    def _garbage(self, cmd_id: str, reason: str, now: int) -> CommandReply:
        self.stats.dropped_garbage += 1
        return CommandReply(id=cmd_id, applied=False, reason=reason, vehicle_time_ns=now)

    def _remember(self, cmd_id: str, reply: CommandReply) -> None:
        self._replies[cmd_id] = reply.SerializeToString()
        while len(self._replies) > self._history:
            self._replies.popitem(last=False)

    def check(self) -> None:
        if self._failure is not None:
            raise LinkError(f"command handler failed: {self._failure}") from self._failure

    def close(self) -> None:
        self._queryable.undeclare()

    def __enter__(self) -> CommandServer:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


class CommandClient:
    """Station side: ``send`` one command and wait for its reply."""

    def __init__(self, session: zenoh.Session, vehicle_id: str) -> None:
        self._session = session
        self.key = keys.key(vehicle_id, "cmd")

    def send(self, cmd: Command, timeout_s: float = 2.0) -> CommandReply:
        """Send ``cmd`` (an id and stamp are filled in if missing) and return the reply.

        Raises LinkError when no reply comes within ``timeout_s``: the vehicle is
        unreachable, or the access-control list dropped the request.  Retrying
        with the same ``cmd`` (same id) is safe.
        """
        if not cmd.id:
            cmd.id = new_command_id()
        if not cmd.stamp_ns:
            cmd.stamp_ns = time.time_ns()
        return self.send_raw(cmd.SerializeToString(), timeout_s, what=f"command {command_kind(cmd)} {cmd.id}")

    def send_raw(self, payload: bytes, timeout_s: float = 2.0, what: str = "command") -> CommandReply:
        """Send any payload on the cmd key (tests use it for garbage); returns the decoded reply.

        A query that finds no route (the vehicle's queryable not, or not yet,
        visible, e.g. while the tether reconnects, or because the ACL hides it)
        returns at once without replies; it is re-sent, same payload and so same
        id, until ``timeout_s`` has passed.
        """
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            replies = self._session.get(
                self.key,
                payload=payload,
                encoding=COMMAND_ENCODING,
                timeout=remaining,
                target=zenoh.QueryTarget.ALL_COMPLETE,
            )
            for reply in replies:
                sample = reply.ok
                if sample is None:
                    continue
                out = CommandReply()
                try:
                    out.ParseFromString(sample.payload.to_bytes())
                except DecodeError as err:
                    raise LinkError(f"{what}: expected a snorkel.CommandReply, but got undecodable bytes") from err
                return out
            time.sleep(min(0.05, max(0.0, deadline - time.monotonic())))
        raise LinkError(f"{what}: no reply within {timeout_s:g}s (vehicle unreachable or not permitted)")
