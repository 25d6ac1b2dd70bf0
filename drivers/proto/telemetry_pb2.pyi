from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class VehicleState(_message.Message):
    __slots__ = ("stamp_ns", "sim_time_s", "u_m_s", "v_m_s", "w_m_s", "r_rad_s", "depth_m", "heading_rad", "yaw_unwrapped_rad", "x_m", "y_m")
    STAMP_NS_FIELD_NUMBER: _ClassVar[int]
    SIM_TIME_S_FIELD_NUMBER: _ClassVar[int]
    U_M_S_FIELD_NUMBER: _ClassVar[int]
    V_M_S_FIELD_NUMBER: _ClassVar[int]
    W_M_S_FIELD_NUMBER: _ClassVar[int]
    R_RAD_S_FIELD_NUMBER: _ClassVar[int]
    DEPTH_M_FIELD_NUMBER: _ClassVar[int]
    HEADING_RAD_FIELD_NUMBER: _ClassVar[int]
    YAW_UNWRAPPED_RAD_FIELD_NUMBER: _ClassVar[int]
    X_M_FIELD_NUMBER: _ClassVar[int]
    Y_M_FIELD_NUMBER: _ClassVar[int]
    stamp_ns: int
    sim_time_s: float
    u_m_s: float
    v_m_s: float
    w_m_s: float
    r_rad_s: float
    depth_m: float
    heading_rad: float
    yaw_unwrapped_rad: float
    x_m: float
    y_m: float
    def __init__(self, stamp_ns: _Optional[int] = ..., sim_time_s: _Optional[float] = ..., u_m_s: _Optional[float] = ..., v_m_s: _Optional[float] = ..., w_m_s: _Optional[float] = ..., r_rad_s: _Optional[float] = ..., depth_m: _Optional[float] = ..., heading_rad: _Optional[float] = ..., yaw_unwrapped_rad: _Optional[float] = ..., x_m: _Optional[float] = ..., y_m: _Optional[float] = ...) -> None: ...

class DofControl(_message.Message):
    __slots__ = ("dof", "controller", "reference_position", "reference_velocity", "reference_acceleration", "measured_position", "measured_velocity", "position_error", "velocity_error", "sliding_surface", "tau_demand", "tau_applied", "saturated", "f_hat", "g_hat", "theta_f_norm", "theta_g_norm", "reference_kind")
    DOF_FIELD_NUMBER: _ClassVar[int]
    CONTROLLER_FIELD_NUMBER: _ClassVar[int]
    REFERENCE_POSITION_FIELD_NUMBER: _ClassVar[int]
    REFERENCE_VELOCITY_FIELD_NUMBER: _ClassVar[int]
    REFERENCE_ACCELERATION_FIELD_NUMBER: _ClassVar[int]
    MEASURED_POSITION_FIELD_NUMBER: _ClassVar[int]
    MEASURED_VELOCITY_FIELD_NUMBER: _ClassVar[int]
    POSITION_ERROR_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_ERROR_FIELD_NUMBER: _ClassVar[int]
    SLIDING_SURFACE_FIELD_NUMBER: _ClassVar[int]
    TAU_DEMAND_FIELD_NUMBER: _ClassVar[int]
    TAU_APPLIED_FIELD_NUMBER: _ClassVar[int]
    SATURATED_FIELD_NUMBER: _ClassVar[int]
    F_HAT_FIELD_NUMBER: _ClassVar[int]
    G_HAT_FIELD_NUMBER: _ClassVar[int]
    THETA_F_NORM_FIELD_NUMBER: _ClassVar[int]
    THETA_G_NORM_FIELD_NUMBER: _ClassVar[int]
    REFERENCE_KIND_FIELD_NUMBER: _ClassVar[int]
    dof: str
    controller: str
    reference_position: float
    reference_velocity: float
    reference_acceleration: float
    measured_position: float
    measured_velocity: float
    position_error: float
    velocity_error: float
    sliding_surface: float
    tau_demand: float
    tau_applied: float
    saturated: bool
    f_hat: float
    g_hat: float
    theta_f_norm: float
    theta_g_norm: float
    reference_kind: str
    def __init__(self, dof: _Optional[str] = ..., controller: _Optional[str] = ..., reference_position: _Optional[float] = ..., reference_velocity: _Optional[float] = ..., reference_acceleration: _Optional[float] = ..., measured_position: _Optional[float] = ..., measured_velocity: _Optional[float] = ..., position_error: _Optional[float] = ..., velocity_error: _Optional[float] = ..., sliding_surface: _Optional[float] = ..., tau_demand: _Optional[float] = ..., tau_applied: _Optional[float] = ..., saturated: _Optional[bool] = ..., f_hat: _Optional[float] = ..., g_hat: _Optional[float] = ..., theta_f_norm: _Optional[float] = ..., theta_g_norm: _Optional[float] = ..., reference_kind: _Optional[str] = ...) -> None: ...

class Control(_message.Message):
    __slots__ = ("stamp_ns", "sim_time_s", "step", "dofs")
    STAMP_NS_FIELD_NUMBER: _ClassVar[int]
    SIM_TIME_S_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    DOFS_FIELD_NUMBER: _ClassVar[int]
    stamp_ns: int
    sim_time_s: float
    step: int
    dofs: _containers.RepeatedCompositeFieldContainer[DofControl]
    def __init__(self, stamp_ns: _Optional[int] = ..., sim_time_s: _Optional[float] = ..., step: _Optional[int] = ..., dofs: _Optional[_Iterable[_Union[DofControl, _Mapping]]] = ...) -> None: ...

class Thruster(_message.Message):
    __slots__ = ("name", "thrust_setpoint_N", "thrust_applied_N", "prop_speed_rad_s", "prop_speed_setpoint_rad_s", "current_A", "saturated", "fault_bits")
    NAME_FIELD_NUMBER: _ClassVar[int]
    THRUST_SETPOINT_N_FIELD_NUMBER: _ClassVar[int]
    THRUST_APPLIED_N_FIELD_NUMBER: _ClassVar[int]
    PROP_SPEED_RAD_S_FIELD_NUMBER: _ClassVar[int]
    PROP_SPEED_SETPOINT_RAD_S_FIELD_NUMBER: _ClassVar[int]
    CURRENT_A_FIELD_NUMBER: _ClassVar[int]
    SATURATED_FIELD_NUMBER: _ClassVar[int]
    FAULT_BITS_FIELD_NUMBER: _ClassVar[int]
    name: str
    thrust_setpoint_N: float
    thrust_applied_N: float
    prop_speed_rad_s: float
    prop_speed_setpoint_rad_s: float
    current_A: float
    saturated: bool
    fault_bits: int
    def __init__(self, name: _Optional[str] = ..., thrust_setpoint_N: _Optional[float] = ..., thrust_applied_N: _Optional[float] = ..., prop_speed_rad_s: _Optional[float] = ..., prop_speed_setpoint_rad_s: _Optional[float] = ..., current_A: _Optional[float] = ..., saturated: _Optional[bool] = ..., fault_bits: _Optional[int] = ...) -> None: ...

class Thrusters(_message.Message):
    __slots__ = ("stamp_ns", "sim_time_s", "thrusters")
    STAMP_NS_FIELD_NUMBER: _ClassVar[int]
    SIM_TIME_S_FIELD_NUMBER: _ClassVar[int]
    THRUSTERS_FIELD_NUMBER: _ClassVar[int]
    stamp_ns: int
    sim_time_s: float
    thrusters: _containers.RepeatedCompositeFieldContainer[Thruster]
    def __init__(self, stamp_ns: _Optional[int] = ..., sim_time_s: _Optional[float] = ..., thrusters: _Optional[_Iterable[_Union[Thruster, _Mapping]]] = ...) -> None: ...

class Node(_message.Message):
    __slots__ = ("name", "node_id", "state", "heartbeat_age_s", "bad_frames", "can_state", "bus_offs")
    NAME_FIELD_NUMBER: _ClassVar[int]
    NODE_ID_FIELD_NUMBER: _ClassVar[int]
    STATE_FIELD_NUMBER: _ClassVar[int]
    HEARTBEAT_AGE_S_FIELD_NUMBER: _ClassVar[int]
    BAD_FRAMES_FIELD_NUMBER: _ClassVar[int]
    CAN_STATE_FIELD_NUMBER: _ClassVar[int]
    BUS_OFFS_FIELD_NUMBER: _ClassVar[int]
    name: str
    node_id: int
    state: str
    heartbeat_age_s: float
    bad_frames: int
    can_state: str
    bus_offs: int
    def __init__(self, name: _Optional[str] = ..., node_id: _Optional[int] = ..., state: _Optional[str] = ..., heartbeat_age_s: _Optional[float] = ..., bad_frames: _Optional[int] = ..., can_state: _Optional[str] = ..., bus_offs: _Optional[int] = ...) -> None: ...

class NodeHealth(_message.Message):
    __slots__ = ("stamp_ns", "sim_time_s", "nodes")
    STAMP_NS_FIELD_NUMBER: _ClassVar[int]
    SIM_TIME_S_FIELD_NUMBER: _ClassVar[int]
    NODES_FIELD_NUMBER: _ClassVar[int]
    stamp_ns: int
    sim_time_s: float
    nodes: _containers.RepeatedCompositeFieldContainer[Node]
    def __init__(self, stamp_ns: _Optional[int] = ..., sim_time_s: _Optional[float] = ..., nodes: _Optional[_Iterable[_Union[Node, _Mapping]]] = ...) -> None: ...

class BusStats(_message.Message):
    __slots__ = ("stamp_ns", "sim_time_s", "frames_rx", "frames_tx", "bad_frames_by_kind", "bus_load_percent", "transport")
    class BadFramesByKindEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: int
        def __init__(self, key: _Optional[str] = ..., value: _Optional[int] = ...) -> None: ...
    STAMP_NS_FIELD_NUMBER: _ClassVar[int]
    SIM_TIME_S_FIELD_NUMBER: _ClassVar[int]
    FRAMES_RX_FIELD_NUMBER: _ClassVar[int]
    FRAMES_TX_FIELD_NUMBER: _ClassVar[int]
    BAD_FRAMES_BY_KIND_FIELD_NUMBER: _ClassVar[int]
    BUS_LOAD_PERCENT_FIELD_NUMBER: _ClassVar[int]
    TRANSPORT_FIELD_NUMBER: _ClassVar[int]
    stamp_ns: int
    sim_time_s: float
    frames_rx: int
    frames_tx: int
    bad_frames_by_kind: _containers.ScalarMap[str, int]
    bus_load_percent: float
    transport: str
    def __init__(self, stamp_ns: _Optional[int] = ..., sim_time_s: _Optional[float] = ..., frames_rx: _Optional[int] = ..., frames_tx: _Optional[int] = ..., bad_frames_by_kind: _Optional[_Mapping[str, int]] = ..., bus_load_percent: _Optional[float] = ..., transport: _Optional[str] = ...) -> None: ...

class Mode(_message.Message):
    __slots__ = ("stamp_ns", "sim_time_s", "mode", "reason", "scenario", "scenario_progress", "failsafe_action")
    STAMP_NS_FIELD_NUMBER: _ClassVar[int]
    SIM_TIME_S_FIELD_NUMBER: _ClassVar[int]
    MODE_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_FIELD_NUMBER: _ClassVar[int]
    SCENARIO_PROGRESS_FIELD_NUMBER: _ClassVar[int]
    FAILSAFE_ACTION_FIELD_NUMBER: _ClassVar[int]
    stamp_ns: int
    sim_time_s: float
    mode: str
    reason: str
    scenario: str
    scenario_progress: float
    failsafe_action: str
    def __init__(self, stamp_ns: _Optional[int] = ..., sim_time_s: _Optional[float] = ..., mode: _Optional[str] = ..., reason: _Optional[str] = ..., scenario: _Optional[str] = ..., scenario_progress: _Optional[float] = ..., failsafe_action: _Optional[str] = ...) -> None: ...
