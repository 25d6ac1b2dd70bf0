"""The station's side of the Zenoh link, on its own thread.

``LinkClient`` owns the Zenoh session: it subscribes to every vehicle->station
telemetry key, watches the vehicle's presence token (and declares the station's
own), sends commands with ``drivers.link.commands.CommandClient`` on a small
worker pool (so an e-stop never waits behind a command that times out), and
optionally records everything it receives to MCAP.

It never touches widgets.  It talks to the app only through ``post`` (the
app's thread-safe ``post_message``): telemetry is coalesced on the link thread
and delivered as one ``TelemetryBatch`` every ``batch_period_s`` (latest sample
per kind; every control sample, for the plots), so a 50 Hz vehicle costs the
UI thread 20-50 messages a second whatever the number of keys.

Every command and its reply go into the log (the station's own recording when it is on, and
the bench's run log when one is given) under one topic name, ``snorkel/<id>/station/cmd`` and
``snorkel/<id>/station/reply``; a command that got no reply is recorded on the reply topic as a
``CommandReply`` with ``applied=false``, ``vehicle_time_ns=0`` (the vehicle never handled it)
and a reason beginning ``NO REPLY``.

Nothing here knows whether the vehicle is on a bench (HIL), in software in the loop or in
the water: only the keys and protobuf messages of docs/link.md matter.
"""

from __future__ import annotations

import threading
import time
import tomllib
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from google.protobuf.message import Message as PbMessage
from textual.message import Message

from drivers import proto
from drivers.link import keys
from drivers.link.commands import CommandClient, command_kind, new_command_id
from drivers.link.config import LinkConfig, open_session
from drivers.link.presence import PresenceWatcher, declare_presence
from drivers.link.telemetry import TelemetrySubscriber
from station.model import VehicleDescription

#: Keys the station subscribes to (bench-only truth and the debug CAN mirror are left out).
TELEMETRY_KINDS: tuple[str, ...] = ("state", "control", "thrusters", "nodes", "bus", "mode", "events")
COMMAND_TIMEOUT_S = 2.0
#: Where commands and replies are logged, under the vehicle's key root (module docstring).
COMMAND_TOPIC, REPLY_TOPIC = keys.STATION_COMMAND_LOG, keys.STATION_REPLY_LOG


def log_topic(vehicle_id: str, name: str) -> str:
    """``snorkel/<vehicle_id>/<name>``: the one topic name of a station record in every log."""
    return f"{keys.root(vehicle_id)}/{name}"


MAX_CONTROL_PER_BATCH = 200


# ---- messages posted to the app ----------------------------------------------------------------


class TelemetryBatch(Message):
    """Coalesced telemetry: ``samples`` is a list of (kind, message, monotonic receive time)."""

    def __init__(self, samples: list[tuple[str, PbMessage, float]]) -> None:
        super().__init__()
        self.samples = samples


class PresenceChanged(Message):
    def __init__(self, present: bool, at_s: float) -> None:
        super().__init__()
        self.present = present
        self.at_s = at_s


class CommandSent(Message):
    def __init__(self, cmd: proto.Command, summary: str) -> None:
        super().__init__()
        self.cmd = cmd
        self.summary = summary


class CommandDone(Message):
    """``reply`` is None when no reply came (``error`` says why)."""

    def __init__(
        self, cmd: proto.Command, summary: str, reply: proto.CommandReply | None, error: str, rtt_ms: float | None
    ) -> None:
        super().__init__()
        self.cmd = cmd
        self.summary = summary
        self.reply = reply
        self.error = error
        self.rtt_ms = rtt_ms


class VehicleDescribed(Message):
    """The vehicle's description from its late-joiner snapshot (station.model.VehicleDescription)."""

    def __init__(self, description: Any) -> None:
        super().__init__()
        self.description = description


class RttMeasured(Message):
    def __init__(self, rtt_ms: float) -> None:
        super().__init__()
        self.rtt_ms = rtt_ms


class RecordingChanged(Message):
    def __init__(self, active: bool, path: str, error: str = "") -> None:
        super().__init__()
        self.active = active
        self.path = path
        self.error = error


class LinkFailed(Message):
    """The link thread failed (the session could not open, or a worker raised)."""

    def __init__(self, error: str) -> None:
        super().__init__()
        self.error = error


def summarize(cmd: proto.Command) -> str:
    """One line for the event log: kind and its fields."""
    kind = command_kind(cmd)
    sub = getattr(cmd, kind) if kind else None
    fields = (
        ", ".join(f"{f.name}={v:g}" if isinstance(v, float) else f"{f.name}={v}" for f, v in sub.ListFields())
        if sub is not None
        else ""
    )
    return f"{kind}({fields})" if fields else kind or "?"


@dataclass
class _Recording:
    path: Path
    queue: Any  # drivers.recorder.RecorderQueue


class LinkClient:
    """Owns one station Zenoh session on its own thread; see the module docstring."""

    def __init__(
        self,
        config: LinkConfig,
        post: Callable[[Message], Any],
        *,
        batch_period_s: float = 0.02,
        ping_period_s: float = 1.0,
        log_dir: Path | str = "logs",
        run_log: Any = None,
    ) -> None:
        self.config = config
        self.vehicle_id = config.vehicle_id
        self._post = post
        self._batch_period_s = batch_period_s
        self._ping_period_s = ping_period_s
        self._log_dir = Path(log_dir)
        self._lock = threading.Lock()
        self._latest: dict[str, tuple[str, PbMessage, float]] = {}
        self._controls: list[tuple[str, PbMessage, float]] = []
        self._events: list[tuple[str, PbMessage, float]] = []
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._session: Any = None
        self._commands: CommandClient | None = None
        self._pool = ThreadPoolExecutor(max_workers=4, thread_name_prefix="station-cmd")
        self._thread = threading.Thread(target=self._run, name="station-link", daemon=True)
        self._recording: _Recording | None = None
        self._run_log = run_log  # the bench's RecorderQueue: every command and reply goes into the run's log
        self.failure: BaseException | None = None
        #: telemetry samples received, by kind ("control", "mode", ...)
        self.received_by_kind: dict[str, int] = {}
        self._snapshot_seen = False
        self._described = False

    # ---- lifecycle -----------------------------------------------------------------------------

    def start(self) -> LinkClient:
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 5.0) -> None:
        self._stop.set()
        self._pool.shutdown(wait=True, cancel_futures=True)
        if self._thread.is_alive():
            self._thread.join(timeout_s)
        self.stop_recording()

    def wait_ready(self, timeout_s: float) -> bool:
        return self._ready.wait(timeout_s)

    def _run(self) -> None:
        subs: list[Any] = []
        token = watcher = None
        try:
            self._session = open_session(self.config)
            self._commands = CommandClient(self._session, self.vehicle_id)
            for kind in TELEMETRY_KINDS:
                subs.append(TelemetrySubscriber(self._session, self.vehicle_id, kind, self._receiver(kind)))
            token = declare_presence(self._session, self.vehicle_id, "station")
            watcher = PresenceWatcher(
                self._session,
                self.vehicle_id,
                "vehicle",
                lambda _k, present, at: self._post(PresenceChanged(present, at)),
            )
            self._ready.set()
            next_ping = time.monotonic()
            ping: Any = None
            while not self._stop.wait(self._batch_period_s):
                self._flush()
                now = time.monotonic()
                if now >= next_ping and (ping is None or ping.done()):
                    next_ping = now + self._ping_period_s
                    ping = self._pool.submit(self._ping)
        except BaseException as err:  # surfaced to the app (the supervisor), never swallowed
            self.failure = err
            self._post(LinkFailed(f"{type(err).__name__}: {err}"))
        finally:
            self._ready.set()
            for s in subs:
                _quietly(s.close)
            if watcher is not None:
                _quietly(watcher.close)
            if token is not None:
                _quietly(token.undeclare)
            if self._session is not None:
                _quietly(self._session.close)

    @property
    def received(self) -> int:
        """Telemetry samples received, every kind."""
        return sum(self.received_by_kind.values())

    # ---- telemetry ---------------------------------------------------------------------------------

    def _receiver(self, kind: str) -> Callable[[PbMessage], None]:
        key = keys.key(self.vehicle_id, kind)

        def on_msg(msg: PbMessage) -> None:
            rx = time.monotonic()
            item = (kind, msg, rx)
            with self._lock:
                self.received_by_kind[kind] = self.received_by_kind.get(kind, 0) + 1
                if kind == "control":
                    if len(self._controls) < MAX_CONTROL_PER_BATCH:
                        self._controls.append(item)
                    else:
                        self._controls[-1] = item
                elif kind == "events":
                    self._events.append(item)
                else:
                    self._latest[kind] = item
                rec = self._recording
            if rec is not None:
                rec.queue.put(key, msg, time.time_ns(), getattr(msg, "stamp_ns", 0) or None)

        return on_msg

    def _flush(self) -> None:
        with self._lock:
            if not (self._latest or self._controls or self._events):
                return
            samples = [*self._latest.values(), *self._controls, *self._events]
            self._latest, self._controls, self._events = {}, [], []
        self._post(TelemetryBatch(samples))

    def _ping(self) -> None:
        """RTT from the late-joiner config query (a vehicle that does not answer just gives no RTT)."""
        t0 = time.monotonic()
        try:
            for reply in self._session.get(keys.key(self.vehicle_id, "config"), timeout=0.5):
                if reply.ok is not None:
                    rx = time.monotonic()
                    self._post(RttMeasured((rx - t0) * 1e3))
                    if not (self._snapshot_seen and self._described):
                        self._late_join(reply.ok.payload.to_bytes(), rx)
                    return
        except Exception:  # noqa: BLE001 - a closing session during shutdown; the next ping retries
            return

    def _late_join(self, payload: bytes, rx: float) -> None:
        """The first config reply (a VehicleSnapshot) gives mode and the rest at once, not after 1 s."""
        snap = proto.VehicleSnapshot()
        try:
            snap.ParseFromString(payload)
        except Exception:  # noqa: BLE001 - not a snapshot: nothing to seed, pings still give the RTT
            return
        if not self._described:
            try:
                desc = VehicleDescription.from_config(tomllib.loads(snap.config_toml))
            except (tomllib.TOMLDecodeError, KeyError, TypeError, ValueError) as err:
                self._described = True  # said once; the station goes on without it
                self._post(LinkFailed(f"the vehicle's snapshot has no usable [vehicle] table: {err}"))
            else:
                if desc is not None:  # None: the vehicle has not run its first step yet; next ping
                    self._described = True
                    self._post(VehicleDescribed(desc))
        if self._snapshot_seen:
            return
        self._snapshot_seen = True
        samples = [
            (kind, getattr(snap, kind), rx)
            for kind in ("mode", "control", "state", "thrusters", "nodes", "bus")
            if snap.HasField(kind)
        ]
        if samples:
            self._post(TelemetryBatch(samples))

    # ---- commands ----------------------------------------------------------------------------------

    def send(self, cmd: proto.Command, timeout_s: float = COMMAND_TIMEOUT_S) -> None:
        """Send ``cmd`` without blocking; a ``CommandSent`` then a ``CommandDone`` are posted."""
        if not cmd.id:
            cmd.id = new_command_id()
        if not cmd.stamp_ns:
            cmd.stamp_ns = time.time_ns()
        summary = summarize(cmd)
        self._post(CommandSent(cmd, summary))
        self._record(COMMAND_TOPIC, cmd)
        try:
            self._pool.submit(self._send, cmd, summary, timeout_s)
        except RuntimeError:  # pool shut down: the app is closing
            self._post(CommandDone(cmd, summary, None, "station is shutting down", None))

    def _send(self, cmd: proto.Command, summary: str, timeout_s: float) -> None:
        t0 = time.monotonic()
        if not self._ready.wait(timeout_s) or self._commands is None:
            self._no_reply(cmd, summary, "link not open")
            return
        try:
            reply = self._commands.send(cmd, max(0.1, timeout_s - (time.monotonic() - t0)))
        except Exception as err:  # noqa: BLE001 - LinkError or a closed session: shown as "no reply"
            self._no_reply(cmd, summary, str(err))
            return
        self._record(REPLY_TOPIC, reply)
        self._post(CommandDone(cmd, summary, reply, reply.reason, (time.monotonic() - t0) * 1e3))

    def _no_reply(self, cmd: proto.Command, summary: str, why: str) -> None:
        """A command without a reply is recorded too (module docstring), then shown as NO REPLY."""
        self._record(REPLY_TOPIC, proto.CommandReply(id=cmd.id, applied=False, reason=f"NO REPLY: {why}"))
        self._post(CommandDone(cmd, summary, None, why, None))

    # ---- recording ---------------------------------------------------------------------------------

    @property
    def recording_path(self) -> str:
        rec = self._recording
        return str(rec.path) if rec is not None else ""

    def start_recording(self) -> None:
        from drivers.recorder import Recorder, RecorderQueue

        if self._recording is not None:
            return
        path = self._log_dir / f"station-{self.vehicle_id}-{time.strftime('%Y%m%d-%H%M%S')}.mcap"
        try:
            self._log_dir.mkdir(parents=True, exist_ok=True)
            rec = Recorder(
                path,
                metadata={"station": {"vehicle_id": self.vehicle_id}},
                on_error=lambda err: self._post(RecordingChanged(False, str(path), str(err))),
            )
        except Exception as err:  # noqa: BLE001 - LogError / OSError: shown, recording stays off
            self._post(RecordingChanged(False, str(path), f"cannot record: {err}"))
            return
        with self._lock:
            self._recording = _Recording(path, RecorderQueue(rec))
        self._post(RecordingChanged(True, str(path)))

    def stop_recording(self) -> None:
        with self._lock:
            rec, self._recording = self._recording, None
        if rec is None:
            return
        rec.queue.close()
        self._post(RecordingChanged(False, str(rec.path)))

    def _record(self, name: str, msg: PbMessage) -> None:
        now, topic = time.time_ns(), log_topic(self.vehicle_id, name)
        rec = self._recording
        if rec is not None:
            rec.queue.put(topic, msg, now)
        if self._run_log is not None:
            self._run_log.put(topic, msg, now)


def _quietly(fn: Callable[[], Any]) -> None:
    try:
        fn()
    except Exception:  # noqa: BLE001 - teardown of an already closed Zenoh object
        pass
