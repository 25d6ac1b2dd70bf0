from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Arm(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class Disarm(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class EmergencyStop(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class SelectController(_message.Message):
    __slots__ = ("dof", "controller")
    DOF_FIELD_NUMBER: _ClassVar[int]
    CONTROLLER_FIELD_NUMBER: _ClassVar[int]
    dof: str
    controller: str
    def __init__(self, dof: _Optional[str] = ..., controller: _Optional[str] = ...) -> None: ...

class SetReference(_message.Message):
    __slots__ = ("dof", "shape", "amplitude", "offset", "frequency_hz", "preset")
    DOF_FIELD_NUMBER: _ClassVar[int]
    SHAPE_FIELD_NUMBER: _ClassVar[int]
    AMPLITUDE_FIELD_NUMBER: _ClassVar[int]
    OFFSET_FIELD_NUMBER: _ClassVar[int]
    FREQUENCY_HZ_FIELD_NUMBER: _ClassVar[int]
    PRESET_FIELD_NUMBER: _ClassVar[int]
    dof: str
    shape: str
    amplitude: float
    offset: float
    frequency_hz: float
    preset: str
    def __init__(self, dof: _Optional[str] = ..., shape: _Optional[str] = ..., amplitude: _Optional[float] = ..., offset: _Optional[float] = ..., frequency_hz: _Optional[float] = ..., preset: _Optional[str] = ...) -> None: ...

class SetGain(_message.Message):
    __slots__ = ("dof", "name", "value")
    DOF_FIELD_NUMBER: _ClassVar[int]
    NAME_FIELD_NUMBER: _ClassVar[int]
    VALUE_FIELD_NUMBER: _ClassVar[int]
    dof: str
    name: str
    value: float
    def __init__(self, dof: _Optional[str] = ..., name: _Optional[str] = ..., value: _Optional[float] = ...) -> None: ...

class InjectFault(_message.Message):
    __slots__ = ("node", "kind", "value", "duration_s")
    NODE_FIELD_NUMBER: _ClassVar[int]
    KIND_FIELD_NUMBER: _ClassVar[int]
    VALUE_FIELD_NUMBER: _ClassVar[int]
    DURATION_S_FIELD_NUMBER: _ClassVar[int]
    node: str
    kind: str
    value: float
    duration_s: float
    def __init__(self, node: _Optional[str] = ..., kind: _Optional[str] = ..., value: _Optional[float] = ..., duration_s: _Optional[float] = ...) -> None: ...

class StartScenario(_message.Message):
    __slots__ = ("name",)
    NAME_FIELD_NUMBER: _ClassVar[int]
    name: str
    def __init__(self, name: _Optional[str] = ...) -> None: ...

class StopScenario(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class Rearm(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class Marker(_message.Message):
    __slots__ = ("text",)
    TEXT_FIELD_NUMBER: _ClassVar[int]
    text: str
    def __init__(self, text: _Optional[str] = ...) -> None: ...

class Command(_message.Message):
    __slots__ = ("id", "stamp_ns", "arm", "disarm", "emergency_stop", "select_controller", "set_reference", "set_gain", "inject_fault", "start_scenario", "stop_scenario", "rearm", "marker")
    ID_FIELD_NUMBER: _ClassVar[int]
    STAMP_NS_FIELD_NUMBER: _ClassVar[int]
    ARM_FIELD_NUMBER: _ClassVar[int]
    DISARM_FIELD_NUMBER: _ClassVar[int]
    EMERGENCY_STOP_FIELD_NUMBER: _ClassVar[int]
    SELECT_CONTROLLER_FIELD_NUMBER: _ClassVar[int]
    SET_REFERENCE_FIELD_NUMBER: _ClassVar[int]
    SET_GAIN_FIELD_NUMBER: _ClassVar[int]
    INJECT_FAULT_FIELD_NUMBER: _ClassVar[int]
    START_SCENARIO_FIELD_NUMBER: _ClassVar[int]
    STOP_SCENARIO_FIELD_NUMBER: _ClassVar[int]
    REARM_FIELD_NUMBER: _ClassVar[int]
    MARKER_FIELD_NUMBER: _ClassVar[int]
    id: str
    stamp_ns: int
    arm: Arm
    disarm: Disarm
    emergency_stop: EmergencyStop
    select_controller: SelectController
    set_reference: SetReference
    set_gain: SetGain
    inject_fault: InjectFault
    start_scenario: StartScenario
    stop_scenario: StopScenario
    rearm: Rearm
    marker: Marker
    def __init__(self, id: _Optional[str] = ..., stamp_ns: _Optional[int] = ..., arm: _Optional[_Union[Arm, _Mapping]] = ..., disarm: _Optional[_Union[Disarm, _Mapping]] = ..., emergency_stop: _Optional[_Union[EmergencyStop, _Mapping]] = ..., select_controller: _Optional[_Union[SelectController, _Mapping]] = ..., set_reference: _Optional[_Union[SetReference, _Mapping]] = ..., set_gain: _Optional[_Union[SetGain, _Mapping]] = ..., inject_fault: _Optional[_Union[InjectFault, _Mapping]] = ..., start_scenario: _Optional[_Union[StartScenario, _Mapping]] = ..., stop_scenario: _Optional[_Union[StopScenario, _Mapping]] = ..., rearm: _Optional[_Union[Rearm, _Mapping]] = ..., marker: _Optional[_Union[Marker, _Mapping]] = ...) -> None: ...

class CommandReply(_message.Message):
    __slots__ = ("id", "applied", "reason", "vehicle_time_ns", "duplicate")
    ID_FIELD_NUMBER: _ClassVar[int]
    APPLIED_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    VEHICLE_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    DUPLICATE_FIELD_NUMBER: _ClassVar[int]
    id: str
    applied: bool
    reason: str
    vehicle_time_ns: int
    duplicate: bool
    def __init__(self, id: _Optional[str] = ..., applied: _Optional[bool] = ..., reason: _Optional[str] = ..., vehicle_time_ns: _Optional[int] = ..., duplicate: _Optional[bool] = ...) -> None: ...
