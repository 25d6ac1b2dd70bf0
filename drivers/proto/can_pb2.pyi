from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional

DESCRIPTOR: _descriptor.FileDescriptor

class CanFrame(_message.Message):
    __slots__ = ("stamp_ns", "arbitration_id", "data", "direction", "bus", "decoded", "message_name", "is_extended_id")
    class DecodedEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: float
        def __init__(self, key: _Optional[str] = ..., value: _Optional[float] = ...) -> None: ...
    STAMP_NS_FIELD_NUMBER: _ClassVar[int]
    ARBITRATION_ID_FIELD_NUMBER: _ClassVar[int]
    DATA_FIELD_NUMBER: _ClassVar[int]
    DIRECTION_FIELD_NUMBER: _ClassVar[int]
    BUS_FIELD_NUMBER: _ClassVar[int]
    DECODED_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_NAME_FIELD_NUMBER: _ClassVar[int]
    IS_EXTENDED_ID_FIELD_NUMBER: _ClassVar[int]
    stamp_ns: int
    arbitration_id: int
    data: bytes
    direction: str
    bus: str
    decoded: _containers.ScalarMap[str, float]
    message_name: str
    is_extended_id: bool
    def __init__(self, stamp_ns: _Optional[int] = ..., arbitration_id: _Optional[int] = ..., data: _Optional[bytes] = ..., direction: _Optional[str] = ..., bus: _Optional[str] = ..., decoded: _Optional[_Mapping[str, float]] = ..., message_name: _Optional[str] = ..., is_extended_id: _Optional[bool] = ...) -> None: ...
