"""What the log reader returns: messages, per-channel counts, a log summary, a check report."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple


class LogMessage(NamedTuple):
    """One message of a log (immutable; a tuple, 3x cheaper to build than a frozen dataclass: a
    replay reads some 40 000 of them)."""

    topic: str
    schema_name: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    message: Any  # decoded protobuf message


@dataclass
class ChannelInfo:
    topic: str
    schema_name: str
    message_encoding: str
    message_count: int = 0
    first_log_time_ns: int | None = None
    last_log_time_ns: int | None = None


@dataclass
class LogInfo:
    path: str
    size_bytes: int
    complete: bool  # footer and summary present
    library: str
    profile: str
    channels: list[ChannelInfo]
    message_count: int
    start_ns: int | None
    end_ns: int | None
    metadata: dict[str, dict[str, str]]
    attachments: list[dict[str, Any]]  # name, media_type, size_bytes

    @property
    def duration_s(self) -> float:
        return 0.0 if self.start_ns is None or self.end_ns is None else (self.end_ns - self.start_ns) / 1e9

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["duration_s"] = self.duration_s
        return d


@dataclass
class CheckReport:
    path: str
    size_bytes: int
    complete: bool  # footer and closing magic found
    readable_bytes: int  # end of the last intact record (of the closing magic, for a complete file)
    channels: list[ChannelInfo]
    message_count: int
    first_log_time_ns: int | None
    last_good_log_time_ns: int | None
    chunks_read: int
    chunks_damaged: int
    undecodable_messages: int
    metadata: list[str]
    attachments: list[str]
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.complete and not self.problems

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["ok"] = self.ok
        return d


@dataclass
class RecoverResult:
    src: CheckReport
    dst: str
    messages_written: int
