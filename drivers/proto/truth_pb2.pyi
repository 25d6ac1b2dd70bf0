from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional

DESCRIPTOR: _descriptor.FileDescriptor

class TruthState(_message.Message):
    __slots__ = ("stamp_ns", "sim_time_s", "x_m", "y_m", "depth_m", "heading_rad", "yaw_unwrapped_rad", "u_m_s", "v_m_s", "w_m_s", "r_rad_s", "prop_speed_rad_s", "thrust_N", "thruster_names", "contact", "surge_distance_m")
    class ContactEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: bool
        def __init__(self, key: _Optional[str] = ..., value: _Optional[bool] = ...) -> None: ...
    STAMP_NS_FIELD_NUMBER: _ClassVar[int]
    SIM_TIME_S_FIELD_NUMBER: _ClassVar[int]
    X_M_FIELD_NUMBER: _ClassVar[int]
    Y_M_FIELD_NUMBER: _ClassVar[int]
    DEPTH_M_FIELD_NUMBER: _ClassVar[int]
    HEADING_RAD_FIELD_NUMBER: _ClassVar[int]
    YAW_UNWRAPPED_RAD_FIELD_NUMBER: _ClassVar[int]
    U_M_S_FIELD_NUMBER: _ClassVar[int]
    V_M_S_FIELD_NUMBER: _ClassVar[int]
    W_M_S_FIELD_NUMBER: _ClassVar[int]
    R_RAD_S_FIELD_NUMBER: _ClassVar[int]
    PROP_SPEED_RAD_S_FIELD_NUMBER: _ClassVar[int]
    THRUST_N_FIELD_NUMBER: _ClassVar[int]
    THRUSTER_NAMES_FIELD_NUMBER: _ClassVar[int]
    CONTACT_FIELD_NUMBER: _ClassVar[int]
    SURGE_DISTANCE_M_FIELD_NUMBER: _ClassVar[int]
    stamp_ns: int
    sim_time_s: float
    x_m: float
    y_m: float
    depth_m: float
    heading_rad: float
    yaw_unwrapped_rad: float
    u_m_s: float
    v_m_s: float
    w_m_s: float
    r_rad_s: float
    prop_speed_rad_s: _containers.RepeatedScalarFieldContainer[float]
    thrust_N: _containers.RepeatedScalarFieldContainer[float]
    thruster_names: _containers.RepeatedScalarFieldContainer[str]
    contact: _containers.ScalarMap[str, bool]
    surge_distance_m: float
    def __init__(self, stamp_ns: _Optional[int] = ..., sim_time_s: _Optional[float] = ..., x_m: _Optional[float] = ..., y_m: _Optional[float] = ..., depth_m: _Optional[float] = ..., heading_rad: _Optional[float] = ..., yaw_unwrapped_rad: _Optional[float] = ..., u_m_s: _Optional[float] = ..., v_m_s: _Optional[float] = ..., w_m_s: _Optional[float] = ..., r_rad_s: _Optional[float] = ..., prop_speed_rad_s: _Optional[_Iterable[float]] = ..., thrust_N: _Optional[_Iterable[float]] = ..., thruster_names: _Optional[_Iterable[str]] = ..., contact: _Optional[_Mapping[str, bool]] = ..., surge_distance_m: _Optional[float] = ...) -> None: ...
