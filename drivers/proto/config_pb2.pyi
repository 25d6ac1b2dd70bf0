from drivers.proto import telemetry_pb2 as _telemetry_pb2
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class VehicleSnapshot(_message.Message):
    __slots__ = ("stamp_ns", "vehicle_id", "config_toml", "mode", "control", "state", "thrusters", "nodes", "bus", "software_version")
    STAMP_NS_FIELD_NUMBER: _ClassVar[int]
    VEHICLE_ID_FIELD_NUMBER: _ClassVar[int]
    CONFIG_TOML_FIELD_NUMBER: _ClassVar[int]
    MODE_FIELD_NUMBER: _ClassVar[int]
    CONTROL_FIELD_NUMBER: _ClassVar[int]
    STATE_FIELD_NUMBER: _ClassVar[int]
    THRUSTERS_FIELD_NUMBER: _ClassVar[int]
    NODES_FIELD_NUMBER: _ClassVar[int]
    BUS_FIELD_NUMBER: _ClassVar[int]
    SOFTWARE_VERSION_FIELD_NUMBER: _ClassVar[int]
    stamp_ns: int
    vehicle_id: str
    config_toml: str
    mode: _telemetry_pb2.Mode
    control: _telemetry_pb2.Control
    state: _telemetry_pb2.VehicleState
    thrusters: _telemetry_pb2.Thrusters
    nodes: _telemetry_pb2.NodeHealth
    bus: _telemetry_pb2.BusStats
    software_version: str
    def __init__(self, stamp_ns: _Optional[int] = ..., vehicle_id: _Optional[str] = ..., config_toml: _Optional[str] = ..., mode: _Optional[_Union[_telemetry_pb2.Mode, _Mapping]] = ..., control: _Optional[_Union[_telemetry_pb2.Control, _Mapping]] = ..., state: _Optional[_Union[_telemetry_pb2.VehicleState, _Mapping]] = ..., thrusters: _Optional[_Union[_telemetry_pb2.Thrusters, _Mapping]] = ..., nodes: _Optional[_Union[_telemetry_pb2.NodeHealth, _Mapping]] = ..., bus: _Optional[_Union[_telemetry_pb2.BusStats, _Mapping]] = ..., software_version: _Optional[str] = ...) -> None: ...
