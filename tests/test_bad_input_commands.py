"""Bad numbers in operator commands: every numeric field of every command kind, given NaN, +-inf or
a value outside its range, is rejected by the real vehicle handler (hil/vehicle_link.py, the one the
CommandServer calls) with a reason that names the field, and nothing changes in the vehicle.
Hypothesis draws the bad values and the other fields (which are valid)."""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_vehicle_link_commands import _view  # everything a command could change

from drivers.can_codec import CanCodec
from drivers.link.loopback import free_port, unique_vehicle_id
from drivers.proto import command_pb2 as C
from hil.operator import LIMITS
from hil.runner import Bench
from hil.vehicle_inputs import VehicleInputs
from hil.vehicle_link import VehicleLink, bench_config

NON_FINITE = st.sampled_from([math.nan, math.inf, -math.inf])


@pytest.fixture(scope="module")
def rig():
    bench = Bench.load("sine-yaw-demo", "yaw=pi")
    vid = unique_vehicle_id("badcmd")
    link = VehicleLink(
        vid,
        f"tcp/127.0.0.1:{free_port()}",
        True,
        10.0,
        bench.ctrl.control_period_s,
        scenario=bench.scenario.name,
        config=bench_config(bench),
        world_timeout_s=0.2,
    )
    vehicle = bench.make_vehicle(VehicleInputs(), CanCodec())
    link.attach(vehicle)
    for k in range(3):
        vehicle.step(k * bench.ctrl.control_period_s)
    yield link, vehicle
    link.close()


def _rejected(rig, field, **kind):
    link, vehicle = rig
    before = _view(vehicle)
    applied, reason = link._handle(C.Command(id="x", **kind))
    assert applied is False
    assert field in reason, reason
    assert _view(vehicle) == before


def _outside(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.one_of(
        NON_FINITE,
        st.floats(max_value=lo, exclude_max=True, allow_nan=False, allow_infinity=False),
        st.floats(min_value=hi, exclude_min=True, allow_nan=False, allow_infinity=False),
    )


SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@SETTINGS
@given(dof=st.sampled_from(["yaw", "surge"]), amplitude=st.data())
def test_set_reference_amplitude_nan_inf_or_beyond_the_dof_limit(rig, dof, amplitude):
    lim = LIMITS[(dof, "velocity")]
    a = amplitude.draw(
        st.one_of(
            NON_FINITE,
            st.floats(min_value=lim, exclude_min=True, allow_infinity=False),
            st.floats(max_value=-lim, exclude_max=True, allow_infinity=False),
        )
    )
    _rejected(rig, "amplitude", set_reference=C.SetReference(dof=dof, shape="sine", amplitude=a, frequency_hz=0.1))


@SETTINGS
@given(
    offset=st.one_of(
        NON_FINITE,
        st.floats(min_value=0.7, exclude_min=True, allow_infinity=False),
        st.floats(max_value=-0.7, exclude_max=True, allow_infinity=False),
    )
)
def test_set_reference_offset_nan_inf_or_beyond_the_limit(rig, offset):
    _rejected(
        rig,
        "offset",
        set_reference=C.SetReference(dof="yaw", shape="sine", amplitude=0.0, offset=offset, frequency_hz=0.1),
    )


@SETTINGS
@given(f=_outside(0.0, 1.0))
def test_set_reference_frequency_nan_inf_negative_or_above_1_hz(rig, f):
    _rejected(rig, "frequency_hz", set_reference=C.SetReference(dof="yaw", shape="sine", amplitude=0.1, frequency_hz=f))


@SETTINGS
@given(
    name=st.sampled_from(["Kp", "Ki"]),
    value=st.one_of(
        NON_FINITE, st.floats(max_value=0.0, allow_infinity=False), st.floats(min_value=1e4, allow_infinity=False)
    ),
)
def test_set_gain_value_nan_inf_non_positive_or_huge(rig, name, value):
    _rejected(rig, "value", set_gain=C.SetGain(dof="yaw", name=name, value=value))


@SETTINGS
@given(value=NON_FINITE, kind=st.sampled_from(["bias", "noise", "delay"]))
def test_inject_fault_value_nan_or_inf(rig, value, kind):
    _rejected(rig, "value", inject_fault=C.InjectFault(node="gyro", kind=kind, value=value, duration_s=1.0))


@SETTINGS
@given(d=st.one_of(NON_FINITE, st.floats(max_value=0.0, exclude_max=True, allow_infinity=False)))
def test_inject_fault_duration_nan_inf_or_negative(rig, d):
    _rejected(rig, "duration_s", inject_fault=C.InjectFault(node="gyro", kind="bias", value=0.1, duration_s=d))


def test_valid_values_of_the_same_fields_are_applied(rig):
    link, vehicle = rig
    ok, why = link._handle(
        C.Command(
            id="ok1", set_reference=C.SetReference(dof="yaw", shape="sine", amplitude=0.2, offset=0.1, frequency_hz=0.1)
        )
    )
    assert ok, why
    assert vehicle.pilot.channels["yaw"].reference.spec.amplitude == pytest.approx(0.2)
    ok, why = link._handle(C.Command(id="ok2", set_gain=C.SetGain(dof="yaw", name="Kp", value=2.5)))
    assert ok, why


# -- the tether's control socket: `set key=value` (drivers/link/tether_control.py) -----------------
TETHER_KEYS = {
    "latency_ms": (0.0, 60_000.0),
    "jitter_ms": (0.0, 60_000.0),
    "loss": (0.0, 1.0),
    "stall_ms": (0.0, 60_000.0),
    "reset_rate_hz": (0.0, 100.0),
    "bandwidth_kbit_s": (1.0, 1e7),
}


@SETTINGS
@given(key=st.sampled_from(sorted(TETHER_KEYS)), data=st.data())
def test_tether_control_set_with_a_bad_number_names_the_key_and_changes_nothing(key, data):
    from drivers.errors import ConfigError
    from drivers.link.tether import Tether
    from drivers.link.tether_control import apply_command

    lo, hi = TETHER_KEYS[key]
    bad = data.draw(st.one_of(st.sampled_from(["nan", "inf", "-inf"]), _outside(lo, hi).map(repr)))
    tether = Tether("tcp/127.0.0.1:0", "tcp/127.0.0.1:9")
    before = tether.impairment
    with pytest.raises(ConfigError, match=key):
        apply_command(tether, f"set latency_ms=5 {key}={bad}")
    assert tether.impairment == before  # not even the valid latency_ms=5 of the same line


def test_tether_control_socket_refuses_a_lan_address_without_allow_lan():
    from drivers.errors import ConfigError
    from drivers.link.tether import Tether
    from drivers.link.tether_control import ControlServer

    with pytest.raises(ConfigError, match="--allow-lan"):
        ControlServer(Tether("tcp/127.0.0.1:0", "tcp/127.0.0.1:9"), host="0.0.0.0")
