"""MCAP recorder: protobuf messages with their schemas embedded, crash-safe chunks.

One :class:`Recorder` writes one MCAP file.  Every protobuf type gets its
``FileDescriptorSet`` as an MCAP schema (encoding ``protobuf``, the layout of
mcap-protobuf-support), so Foxglove, ``rerun LOG.mcap`` and
``drivers.logread`` decode the fields without our code.

Crash safety: messages are grouped into zstd chunks that are closed and handed
to the OS when they reach ``chunk_size`` bytes or are ``chunk_duration_s`` old,
whichever comes first.  A ``kill -9`` of the recorder therefore loses only the
chunk in progress (at most ``chunk_duration_s`` of data, 0.5 s by default);
``snorkel-hil log recover`` rewrites what is left into a valid file.  Pass
``fsync=True`` to survive a power cut as well (each closed chunk is fsynced).

Failures: an unwritable folder or a full disk at open raises
:class:`drivers.errors.LogError`.  A write error later (disk full mid-run) puts the
recorder in the ``failed`` state: the error is reported once to ``on_error``
(the caller's supervisor), later writes are counted in ``dropped`` and
ignored, and the caller keeps running -- the bench keeps controlling the
vehicle when its log breaks.

:class:`RecorderQueue` puts a background thread and a bounded queue in front
of a Recorder so that the control loop never waits on the disk.

Timestamps are integer nanoseconds (log time = when recorded, publish time =
when the message was produced).
"""

from __future__ import annotations

import collections
import errno
import io
import mimetypes
import os
import threading
import time
from collections.abc import Callable, Mapping
from enum import Enum
from pathlib import Path
from typing import IO, Any

from google.protobuf.message import Message
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_protobuf.schema import build_file_descriptor_set

from drivers.errors import LogError

__all__ = [
    "Recorder",
    "RecorderQueue",
    "RecorderState",
    "PROFILE",
]

#: MCAP header profile (free text; mcap's well-known profiles are ROS ones).
PROFILE = ""
LIBRARY = "snorkel-hil recorder"

ErrorCallback = Callable[[LogError], None]


class RecorderState(str, Enum):
    OPEN = "open"
    FAILED = "failed"
    CLOSED = "closed"


def _describe_os_error(err: OSError) -> str:
    if err.errno in (errno.ENOSPC, errno.EDQUOT):
        return "disk full"
    if err.errno == errno.EFBIG:
        return "file too large for this file system or limit"
    if err.errno in (errno.EACCES, errno.EPERM):
        return "permission denied"
    if err.errno == errno.EROFS:
        return "read-only file system"
    if err.errno == errno.ENOENT:
        return "folder does not exist"
    return err.strerror or str(err)


class Recorder:
    """Write protobuf messages to one MCAP file.

    :param path: file to create (its folder must exist), or a binary stream
        (e.g. ``io.BytesIO``), which the recorder does not close.
    :param metadata: MCAP metadata records written at open, ``{name: {key: value}}``
        (run metadata: config files, truth profile, seed, versions, git revision).
    :param chunk_duration_s: close a chunk once it holds messages this old
        (bounds what a kill -9 loses).
    :param chunk_size: close a chunk once it holds this many bytes.
    :param compression: ``"zstd"``, ``"lz4"`` or ``"none"``.
    :param fsync: fsync the file after each chunk (power-cut safety, slower).
    :param on_error: called once, from the writing thread, when a write fails.

    Not thread-safe: use one thread, or :class:`RecorderQueue`.
    """

    def __init__(
        self,
        path: str | os.PathLike[str] | IO[bytes],
        metadata: Mapping[str, Mapping[str, str]] | None = None,
        chunk_duration_s: float = 0.5,
        *,
        chunk_size: int = 1024 * 1024,
        compression: str = "zstd",
        fsync: bool = False,
        on_error: ErrorCallback | None = None,
    ) -> None:
        if chunk_duration_s <= 0:
            raise ValueError(f"chunk_duration_s must be > 0, got {chunk_duration_s}")
        try:
            comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
        except KeyError:
            raise ValueError(f"compression must be one of zstd, lz4, none; got {compression!r}") from None
        self.chunk_duration_s = float(chunk_duration_s)
        self._chunk_duration_ns = int(chunk_duration_s * 1e9)
        self._fsync = fsync
        self.on_error = on_error
        self.state = RecorderState.OPEN
        self.error: LogError | None = None
        self.dropped = 0  # messages not written because the recorder failed or was closed
        self.message_count = 0
        self.chunks_written = 0
        self._channels: dict[str, tuple[int, type[Message]]] = {}
        self._schemas: dict[str, int] = {}
        self._chunk_started_ns: int | None = None  # monotonic ns of first message in open chunk

        if isinstance(path, (str, os.PathLike)):
            self.path: Path | None = Path(path)
            self.name = str(self.path)
            try:
                self._stream: IO[bytes] = open(self.path, "wb")
            except OSError as err:
                raise LogError(f"cannot create log {self.name}: {_describe_os_error(err)}") from err
            self._owns_stream = True
        else:
            self.path = None
            self.name = getattr(path, "name", None) or f"<{type(path).__name__}>"
            self._stream = path
            self._owns_stream = False
        try:
            self._writer = McapWriter(self._stream, chunk_size=chunk_size, compression=comp)
            self._writer.start(profile=PROFILE, library=LIBRARY)
            for name, data in (metadata or {}).items():
                self._add_metadata(name, data)
            self._stream.flush()  # a full disk or a bad device shows up here, at open
            if self._fsync:
                self._do_fsync()
        except OSError as err:
            self._close_stream_quietly()
            raise LogError(f"cannot write log {self.name}: {_describe_os_error(err)}") from err

    # ---- writing ----------------------------------------------------------------

    @property
    def ok(self) -> bool:
        return self.state is RecorderState.OPEN

    def write(
        self, topic: str, message: Any, log_time_ns: int, publish_time_ns: int | None = None, sequence: int = 0
    ) -> bool:
        """Record one protobuf ``message`` on ``topic``; returns False if it was dropped."""
        return self.write_serialized(
            topic, type(message), message.SerializeToString(), log_time_ns, publish_time_ns, sequence
        )

    def write_serialized(
        self,
        topic: str,
        message_type: type[Message],
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        sequence: int = 0,
    ) -> bool:
        """Record an already serialized message of protobuf class ``message_type``."""
        if self.state is not RecorderState.OPEN:
            self.dropped += 1
            return False
        try:
            entry = self._channels.get(topic)
            if entry is None:
                channel_id = self._register(topic, message_type)
            else:
                channel_id, known_type = entry
                if known_type is not message_type:
                    raise TypeError(
                        f"topic {topic!r} records {known_type.DESCRIPTOR.full_name}, "
                        f"got a {message_type.DESCRIPTOR.full_name}"
                    )
            now = time.monotonic_ns()
            if self._chunk_started_ns is None:
                self._chunk_started_ns = now
            self._writer.add_message(
                channel_id=channel_id,
                log_time=log_time_ns,
                data=data,
                publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
                sequence=sequence,
            )
            self.message_count += 1
            if now - self._chunk_started_ns >= self._chunk_duration_ns:
                self._flush_chunk()
            return True
        except OSError as err:
            self._fail(err)
            self.dropped += 1
            return False

    def _register(self, topic: str, message_type: type[Message]) -> int:
        full_name = message_type.DESCRIPTOR.full_name
        schema_id = self._schemas.get(full_name)
        if schema_id is None:
            fds = build_file_descriptor_set(message_type)
            schema_id = self._writer.register_schema(
                name=full_name, encoding=SchemaEncoding.Protobuf, data=fds.SerializeToString()
            )
            self._schemas[full_name] = schema_id
        channel_id = self._writer.register_channel(
            topic=topic, message_encoding=MessageEncoding.Protobuf, schema_id=schema_id
        )
        self._channels[topic] = (channel_id, message_type)
        return channel_id

    def tick(self) -> None:
        """Close the open chunk if it is older than ``chunk_duration_s`` (call when idle)."""
        if (
            self.state is RecorderState.OPEN
            and self._chunk_started_ns is not None
            and time.monotonic_ns() - self._chunk_started_ns >= self._chunk_duration_ns
        ):
            try:
                self._flush_chunk()
            except OSError as err:
                self._fail(err)

    def flush(self) -> None:
        """Close the open chunk now and hand everything to the OS."""
        if self.state is RecorderState.OPEN:
            try:
                self._flush_chunk()
            except OSError as err:
                self._fail(err)

    def _flush_chunk(self) -> None:
        self._writer.flush()  # finishes the chunk + its message indexes, flushes the stream
        self._chunk_started_ns = None
        self.chunks_written += 1
        if self._fsync:
            self._do_fsync()

    def _do_fsync(self) -> None:
        try:
            fileno = self._stream.fileno()
        except (AttributeError, io.UnsupportedOperation, ValueError):
            return
        os.fsync(fileno)

    # ---- metadata and attachments ---------------------------------------------------

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Add an MCAP metadata record ``name`` with string keys and values."""
        if self.state is not RecorderState.OPEN:
            return
        try:
            self._add_metadata(name, data)
        except OSError as err:
            self._fail(err)

    def _add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        bad = {k: type(v).__name__ for k, v in data.items() if not isinstance(k, str) or not isinstance(v, str)}
        if bad:
            raise TypeError(f"metadata {name!r}: keys and values must be str, got {bad}")
        self._writer.add_metadata(name, dict(data))

    def add_attachment(
        self,
        name: str,
        data: bytes,
        media_type: str = "application/octet-stream",
        log_time_ns: int | None = None,
        create_time_ns: int = 0,
    ) -> None:
        """Add an MCAP attachment (e.g. a config file) to the log."""
        if self.state is not RecorderState.OPEN:
            return
        try:
            self._writer.add_attachment(
                create_time=create_time_ns,
                log_time=time.time_ns() if log_time_ns is None else log_time_ns,
                name=name,
                media_type=media_type,
                data=bytes(data),
            )
        except OSError as err:
            self._fail(err)

    def attach_file(self, path: str | os.PathLike[str], name: str | None = None, media_type: str | None = None) -> None:
        """Attach a file from disk (config TOML, DBC, ...); ``name`` defaults to its path."""
        p = Path(path)
        try:
            data = p.read_bytes()
            mtime_ns = p.stat().st_mtime_ns
        except OSError as err:
            raise LogError(f"cannot attach {p}: {_describe_os_error(err)}") from err
        if media_type is None:
            media_type = {".toml": "application/toml", ".dbc": "text/plain", ".proto": "text/plain"}.get(
                p.suffix.lower()
            ) or (mimetypes.guess_type(p.name)[0] or "application/octet-stream")
        self.add_attachment(name or str(path), data, media_type, create_time_ns=mtime_ns)

    # ---- closing and failure ---------------------------------------------------------

    def close(self) -> None:
        """Write the summary and footer and close the file. Idempotent; never raises OSError."""
        if self.state is RecorderState.OPEN:
            try:
                self._writer.finish()
                self._stream.flush()
                if self._fsync:
                    self._do_fsync()
            except OSError as err:
                self._fail(err)
        if self.state is not RecorderState.FAILED:
            self.state = RecorderState.CLOSED
        self._close_stream_quietly()

    def _fail(self, err: OSError) -> None:
        if self.state is RecorderState.FAILED:
            return
        self.state = RecorderState.FAILED
        self.error = LogError(
            f"recording to {self.name} stopped: {_describe_os_error(err)}; "
            f"{self.message_count} messages were written before the error "
            "(run `snorkel-hil log recover` on the file)"
        )
        self.error.__cause__ = err
        self._close_stream_quietly()
        if self.on_error is not None:
            self.on_error(self.error)

    def _close_stream_quietly(self) -> None:
        if not self._owns_stream:
            return
        try:
            self._stream.close()
        except OSError:
            pass

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class RecorderQueue:
    """Non-blocking front of a :class:`Recorder`: a bounded queue drained by one thread.

    ``put`` serializes the message in the caller's thread (so the caller may
    reuse it) and never waits: when the queue is full the message is dropped
    and counted in ``dropped_queue_full``.  Safe to call from several threads.
    Failures go once to the recorder's ``on_error``: the recorder's write
    error, and the first item it rejected (e.g. a second type on a topic;
    later ones are counted in ``rejected``); ``error`` holds them.
    """

    def __init__(self, recorder: Recorder, maxsize: int = 100_000, poll_s: float = 0.005) -> None:
        self.recorder = recorder
        self.maxsize = maxsize
        self._poll_s = poll_s
        self._items: collections.deque[tuple[Any, ...]] = collections.deque()
        self._drop_lock = threading.Lock()
        self.dropped_queue_full = 0
        self.rejected = 0  # items the recorder refused (programming errors), reported once
        self.thread_error: LogError | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mcap-recorder", daemon=True)
        self._thread.start()

    @property
    def error(self) -> LogError | None:
        return self.recorder.error or self.thread_error

    @property
    def dropped(self) -> int:
        """Messages not recorded: queue full, rejected, or recorder failed."""
        return self.dropped_queue_full + self.rejected + self.recorder.dropped

    def __len__(self) -> int:
        return len(self._items)

    def put(
        self, topic: str, message: Any, log_time_ns: int, publish_time_ns: int | None = None, sequence: int = 0
    ) -> bool:
        """Queue one message; False if it was dropped (queue full or recorder stopped)."""
        if len(self._items) >= self.maxsize or self._stop.is_set():
            with self._drop_lock:
                self.dropped_queue_full += 1
            return False
        # deque.append is atomic under the GIL; serialize now so the caller may reuse `message`
        self._items.append(
            (0, topic, type(message), message.SerializeToString(), log_time_ns, publish_time_ns, sequence)
        )
        return True

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        self._items.append((1, name, dict(data)))

    def add_attachment(self, name: str, data: bytes, media_type: str = "application/octet-stream") -> None:
        self._items.append((2, name, bytes(data), media_type))

    def _run(self) -> None:
        rec = self.recorder
        items = self._items
        while True:
            while items:
                item = items.popleft()
                try:
                    if item[0] == 0:
                        rec.write_serialized(*item[1:])
                    elif item[0] == 1:
                        rec.add_metadata(item[1], item[2])
                    else:
                        rec.add_attachment(item[1], item[2], item[3])
                except Exception as err:  # a bad item (wrong type on a topic...): report once, go on
                    self.rejected += 1
                    if self.thread_error is None:
                        self.thread_error = LogError(
                            f"recorder for {rec.name} rejected an item: {type(err).__name__}: {err} "
                            "(further rejections are only counted)"
                        )
                        self.thread_error.__cause__ = err
                        if rec.on_error is not None:
                            rec.on_error(self.thread_error)
            rec.tick()
            if self._stop.is_set() and not items:
                break
            time.sleep(self._poll_s)

    def close(self, timeout_s: float | None = 30.0) -> None:
        """Drain the queue, then close the recorder."""
        self._stop.set()
        self._thread.join(timeout_s)
        self.recorder.close()

    def __enter__(self) -> RecorderQueue:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
