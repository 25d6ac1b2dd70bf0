from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from typing import ClassVar as _ClassVar, Optional as _Optional

DESCRIPTOR: _descriptor.FileDescriptor

class Event(_message.Message):
    __slots__ = ("stamp_ns", "sim_time_s", "source", "severity", "text")
    STAMP_NS_FIELD_NUMBER: _ClassVar[int]
    SIM_TIME_S_FIELD_NUMBER: _ClassVar[int]
    SOURCE_FIELD_NUMBER: _ClassVar[int]
    SEVERITY_FIELD_NUMBER: _ClassVar[int]
    TEXT_FIELD_NUMBER: _ClassVar[int]
    stamp_ns: int
    sim_time_s: float
    source: str
    severity: str
    text: str
    def __init__(self, stamp_ns: _Optional[int] = ..., sim_time_s: _Optional[float] = ..., source: _Optional[str] = ..., severity: _Optional[str] = ..., text: _Optional[str] = ...) -> None: ...

class LinkState(_message.Message):
    __slots__ = ("stamp_ns", "up", "rtt_ms", "missed_step_fraction", "since_last_telemetry_s")
    STAMP_NS_FIELD_NUMBER: _ClassVar[int]
    UP_FIELD_NUMBER: _ClassVar[int]
    RTT_MS_FIELD_NUMBER: _ClassVar[int]
    MISSED_STEP_FRACTION_FIELD_NUMBER: _ClassVar[int]
    SINCE_LAST_TELEMETRY_S_FIELD_NUMBER: _ClassVar[int]
    stamp_ns: int
    up: bool
    rtt_ms: float
    missed_step_fraction: float
    since_last_telemetry_s: float
    def __init__(self, stamp_ns: _Optional[int] = ..., up: _Optional[bool] = ..., rtt_ms: _Optional[float] = ..., missed_step_fraction: _Optional[float] = ..., since_last_telemetry_s: _Optional[float] = ...) -> None: ...
