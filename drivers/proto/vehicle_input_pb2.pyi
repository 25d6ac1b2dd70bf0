from drivers.proto import command_pb2 as _command_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class AppliedInput(_message.Message):
    __slots__ = ("command", "mode", "reason", "failsafe_action")
    COMMAND_FIELD_NUMBER: _ClassVar[int]
    MODE_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    FAILSAFE_ACTION_FIELD_NUMBER: _ClassVar[int]
    command: _command_pb2.Command
    mode: str
    reason: str
    failsafe_action: str
    def __init__(self, command: _Optional[_Union[_command_pb2.Command, _Mapping]] = ..., mode: _Optional[str] = ..., reason: _Optional[str] = ..., failsafe_action: _Optional[str] = ...) -> None: ...

class VehicleInput(_message.Message):
    __slots__ = ("kind", "step", "health_now_s", "ingest_clock_s", "applied", "to_step", "dropped")
    class Kind(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
        __slots__ = ()
        STEP_SYNC: _ClassVar[VehicleInput.Kind]
        STEP_TIMER: _ClassVar[VehicleInput.Kind]
        LATE_SYNC: _ClassVar[VehicleInput.Kind]
        RESYNC: _ClassVar[VehicleInput.Kind]
        STALL: _ClassVar[VehicleInput.Kind]
        DRAIN_END: _ClassVar[VehicleInput.Kind]
    STEP_SYNC: VehicleInput.Kind
    STEP_TIMER: VehicleInput.Kind
    LATE_SYNC: VehicleInput.Kind
    RESYNC: VehicleInput.Kind
    STALL: VehicleInput.Kind
    DRAIN_END: VehicleInput.Kind
    KIND_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    HEALTH_NOW_S_FIELD_NUMBER: _ClassVar[int]
    INGEST_CLOCK_S_FIELD_NUMBER: _ClassVar[int]
    APPLIED_FIELD_NUMBER: _ClassVar[int]
    TO_STEP_FIELD_NUMBER: _ClassVar[int]
    DROPPED_FIELD_NUMBER: _ClassVar[int]
    kind: VehicleInput.Kind
    step: int
    health_now_s: float
    ingest_clock_s: _containers.RepeatedScalarFieldContainer[float]
    applied: _containers.RepeatedCompositeFieldContainer[AppliedInput]
    to_step: int
    dropped: int
    def __init__(self, kind: _Optional[_Union[VehicleInput.Kind, str]] = ..., step: _Optional[int] = ..., health_now_s: _Optional[float] = ..., ingest_clock_s: _Optional[_Iterable[float]] = ..., applied: _Optional[_Iterable[_Union[AppliedInput, _Mapping]]] = ..., to_step: _Optional[int] = ..., dropped: _Optional[int] = ...) -> None: ...
