"""The soak's scripted station: a station session through the tether, as the TUI's is.

It declares the station's presence (so the vehicle runs with a station: disarmed at start,
failsafe when the link is lost), and sends commands with drivers.link.commands.CommandClient, the
client the station's link thread uses, on a small worker pool as the station does (a command that
waits for its reply through a cut never holds up the next).  Every command and its reply, or a
``NO REPLY`` record when none came within the timeout, go into a log part under the station's log
topics (drivers.link.keys.STATION_COMMAND_LOG / STATION_REPLY_LOG), which the bench joins into the
run's log (hil/bench_run.py, the station part).

``outcomes`` has one :class:`Outcome` per command sent: answered (the reply and its round trip) or
timed out, never neither once :meth:`close` has returned.
"""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drivers import proto
from drivers.errors import LinkError
from drivers.link import keys
from drivers.link.commands import CommandClient, new_command_id
from drivers.link.config import LinkConfig, open_session
from drivers.link.presence import PresenceWatcher, declare_presence
from drivers.recorder import Recorder, RecorderQueue

#: The station's command timeout (station/link_client.py uses the same 2 s).
COMMAND_TIMEOUT_S = 2.0


@dataclass
class Outcome:
    """What became of one command (times: monotonic s)."""

    id: str
    kind: str
    why: str
    expect_applied: bool | None
    sent_s: float
    done_s: float | None = None
    applied: bool | None = None  # None: no reply
    reason: str = ""
    reply_id: str = ""
    timed_out: bool = False

    @property
    def rtt_s(self) -> float | None:
        return None if self.done_s is None or self.timed_out else self.done_s - self.sent_s


def make_command(kind: str, fields: dict[str, Any]) -> proto.Command:
    """A ``snorkel.Command`` of oneof ``kind`` with ``fields``, a fresh id and stamp."""
    cmd = proto.Command(id=new_command_id(), stamp_ns=time.time_ns())
    sub = getattr(cmd, kind)
    sub.SetInParent()
    for name, value in fields.items():
        setattr(sub, name, value)
    return cmd


class ScriptedStation:
    def __init__(
        self,
        vehicle_id: str,
        connect: str,
        log: Path,
        *,
        security: Any = None,
        workers: int = 16,
        timeout_s: float = COMMAND_TIMEOUT_S,
    ) -> None:
        self.vehicle_id = vehicle_id
        self.timeout_s = timeout_s
        self.session = open_session(LinkConfig("station", vehicle_id, connect=(connect,), security=security))
        self.token = declare_presence(self.session, vehicle_id, "station")
        self.vehicle = PresenceWatcher(self.session, vehicle_id, "vehicle")
        self.client = CommandClient(self.session, vehicle_id)
        self.log = RecorderQueue(Recorder(log, metadata={"station": {"vehicle_id": vehicle_id, "client": "soak"}}))
        self._topics = {
            "cmd": f"{keys.root(vehicle_id)}/{keys.STATION_COMMAND_LOG}",
            "reply": f"{keys.root(vehicle_id)}/{keys.STATION_REPLY_LOG}",
        }
        self._pool = ThreadPoolExecutor(workers, thread_name_prefix="soak-cmd")
        self._lock = threading.Lock()
        self.outcomes: dict[str, Outcome] = {}
        self.replies_per_id: dict[str, int] = {}

    def send(self, kind: str, fields: dict[str, Any], why: str = "", expect_applied: bool | None = None) -> Outcome:
        """Send one command without blocking; its :class:`Outcome` fills in when the reply comes."""
        cmd = make_command(kind, fields)
        out = Outcome(cmd.id, kind, why, expect_applied, time.monotonic())
        with self._lock:
            self.outcomes[cmd.id] = out
        self.log.put(self._topics["cmd"], cmd, time.time_ns())
        self._pool.submit(self._send, cmd, out)
        return out

    def _send(self, cmd: proto.Command, out: Outcome) -> None:
        try:
            reply = self.client.send(cmd, self.timeout_s)
        except LinkError as err:
            self.log.put(
                self._topics["reply"],
                proto.CommandReply(id=cmd.id, applied=False, reason=f"NO REPLY: {err}"),
                time.time_ns(),
            )
            out.timed_out, out.reason, out.done_s = True, str(err), time.monotonic()
            return
        self.log.put(self._topics["reply"], reply, time.time_ns())
        with self._lock:
            self.replies_per_id[reply.id] = self.replies_per_id.get(reply.id, 0) + 1
        out.applied, out.reason, out.reply_id, out.done_s = reply.applied, reply.reason, reply.id, time.monotonic()

    def send_until_applied(self, kind: str, fields: dict[str, Any], why: str, within_s: float) -> Outcome | None:
        """Send ``kind`` again (a new command each time) until one is applied, for up to ``within_s``;
        the applied outcome, or None."""
        end = time.monotonic() + within_s
        while time.monotonic() < end:
            out = self.send(kind, fields, why, None)
            while out.done_s is None and time.monotonic() < end + self.timeout_s:
                time.sleep(0.02)
            if out.applied:
                return out
            time.sleep(0.2)
        return None

    def close(self) -> None:
        """Wait for every command's outcome, then close the session and the log part."""
        self._pool.shutdown(wait=True)
        self.vehicle.close()
        self.token.undeclare()
        self.session.close()
        self.log.close()
