"""The DBC and the fast codec: same bytes and values as cantools, strict decode, bus load."""

from __future__ import annotations

import hashlib
import json
import math

import cantools
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers import dbc_description
from drivers.can_codec import BadFrameCounter, CanCodec, FrameError, bus_load_percent, default_dbc_path, frame_bits

CODEC = CanCodec()
DB = cantools.database.load_file(str(default_dbc_path()), strict=True)
MESSAGES = sorted(m.name for m in DB.messages)


# --------------------------------------------------------------------------- the DBC


def test_node_ids_and_canopen_ids():
    ids = {n: CODEC.node_id(n) for n in CODEC.node_names()}
    assert ids == {
        "thruster_port": 1,
        "thruster_stbd": 2,
        "thruster_vfwd": 3,
        "thruster_vaft": 4,
        "gyro": 5,
        "hmr3000": 6,
        "pressure": 7,
        "dvl": 8,
        "vehicle": 16,
        "world": 32,
    }
    assert CODEC.frame_id("SYNC") == 0x080
    for i, t in enumerate(("PORT", "STBD", "VFWD", "VAFT"), start=1):
        assert CODEC.frame_id(f"THR_SETPOINT_{t}") == 0x200 + i
        assert CODEC.frame_id(f"THR_STATUS_{t}") == 0x180 + i
    assert [CODEC.frame_id(m) for m in ("GYRO_RATES", "HMR3000_ATTITUDE", "PRESSURE_DEPTH", "DVL_VELOCITY")] == [
        0x185,
        0x186,
        0x187,
        0x188,
    ]
    for node, nid in ids.items():
        assert CODEC.frame_id(f"HEARTBEAT_{node.upper()}") == 0x700 + nid
        assert CODEC.length(f"HEARTBEAT_{node.upper()}") == 1
        if nid <= 8:
            assert CODEC.frame_id(f"EMCY_{node.upper()}") == 0x080 + nid
            assert CODEC.length(f"EMCY_{node.upper()}") == 8
        else:
            assert f"EMCY_{node.upper()}" not in CODEC.message_names()
    assert CODEC.message_name(0x720) == "HEARTBEAT_WORLD"
    assert len(CODEC.message_names()) == 1 + 4 + 4 + 4 + 8 + 10


def test_rates_lengths_senders_and_scales():
    assert CODEC.cycle_time_s("HMR3000_ATTITUDE") == pytest.approx(0.05)
    for name in ("SYNC", "THR_SETPOINT_PORT", "THR_STATUS_VAFT", "GYRO_RATES", "PRESSURE_DEPTH", "DVL_VELOCITY"):
        assert CODEC.cycle_time_s(name) == pytest.approx(0.1)
    assert CODEC.cycle_time_s("EMCY_DVL") is None  # event-driven
    assert CODEC.heartbeat_period_s("gyro") == pytest.approx(0.1)
    assert CODEC.length("PRESSURE_DEPTH") == 6 and CODEC.length("THR_SETPOINT_STBD") == 4
    assert CODEC.messages_sent_by("world") == ["SYNC", "HEARTBEAT_WORLD"]
    assert set(CODEC.messages_sent_by("vehicle")) == {
        "THR_SETPOINT_PORT",
        "THR_SETPOINT_STBD",
        "THR_SETPOINT_VFWD",
        "THR_SETPOINT_VAFT",
        "HEARTBEAT_VEHICLE",
    }
    assert CODEC.frame_ids_sent_by("pressure") == {0x187, 0x087, 0x707}
    assert CODEC.signal_scale("GYRO_RATES", "yaw_rate_rad_s") == pytest.approx(math.radians(0.14), rel=1e-12)
    assert CODEC.signal_scale("HMR3000_ATTITUDE", "heading_rad") == pytest.approx(math.radians(0.1), rel=1e-12)
    assert CODEC.signal_range("HMR3000_ATTITUDE", "heading_rad") == pytest.approx((0.0, 2 * math.pi))
    assert CODEC.signal_scale("PRESSURE_DEPTH", "depth_m") == 0.05
    assert CODEC.signal_scale("DVL_VELOCITY", "surge_m_s") == 0.001
    assert CODEC.choices("HEARTBEAT_GYRO", "state") == {
        0: "boot_up",
        4: "stopped",
        5: "operational",
        127: "pre_operational",
    }
    assert CODEC.bitrate == 500_000


# --------------------------------------------------------------------------- equivalence with cantools


@st.composite
def message_and_values(draw, inside: bool = True):
    name = draw(st.sampled_from(MESSAGES))
    msg = DB.get_message_by_name(name)
    values = {}
    for s in msg.signals:
        lo, hi = s.minimum, s.maximum
        if inside:
            # include exact boundaries and exact half-quantum points (rounding ties)
            raw = draw(st.integers(round(lo / s.scale), round(hi / s.scale)))
            v = draw(
                st.one_of(
                    st.floats(lo, hi, allow_nan=False),
                    st.just(raw * s.scale),
                    st.just((raw + 0.5) * s.scale),
                    st.just((raw - 0.5) * s.scale),
                    st.sampled_from([lo, hi]),
                )
            )
            v = min(max(v, lo), hi)
        else:
            v = draw(st.floats(allow_nan=True, allow_infinity=True))
        values[s.name] = v
    return name, values


@settings(max_examples=3000, deadline=None)
@given(message_and_values())
def test_encode_decode_equal_cantools_bit_for_bit(mv):
    name, values = mv
    msg = DB.get_message_by_name(name)
    ours = CODEC.encode(name, values)
    assert ours == msg.encode(values, scaling=True, padding=False, strict=True)
    got_name, decoded = CODEC.decode(msg.frame_id, ours)
    assert got_name == name
    assert decoded == msg.decode(ours, decode_choices=False, allow_excess=False)
    for s in msg.signals:  # round trip within half a quantum
        assert abs(decoded[s.name] - values[s.name]) <= s.scale / 2 + 1e-12
    assert CODEC.quantise(name, values) == decoded


@settings(max_examples=3000, deadline=None)
@given(message_and_values(inside=False))
def test_encode_rejects_what_cantools_rejects(mv):
    name, values = mv
    msg = DB.get_message_by_name(name)
    try:
        expected = msg.encode(values, scaling=True, padding=False, strict=True)
    except Exception:
        expected = None
    if expected is None or any(math.isnan(v) or math.isinf(v) for v in values.values()):
        with pytest.raises(FrameError) as err:
            CODEC.encode(name, values)
        assert err.value.kind == "out_of_range"
        assert name in str(err.value) and "expected a value in [" in str(err.value)
    else:
        assert CODEC.encode(name, values) == expected


def _outcome(f, *args):
    """What a call gives: its value with every value's type, or its exception's type and text."""
    try:
        out = f(*args)
    except Exception as err:  # noqa: BLE001 - compared, not swallowed
        return ("raised", type(err), str(err), getattr(err, "kind", None))
    return ("value", [(k, v, type(v)) for k, v in out.items()])


@settings(max_examples=3000, deadline=None)
@given(st.one_of(message_and_values(), message_and_values(inside=False)))
def test_transcode_is_decode_of_encode_exactly_values_types_and_errors(mv):
    # the in-process path's one-call quantisation against the clear two-step path it replaces
    name, values = mv
    fid, enc, dec, trans = CODEC.message_functions(name)
    assert _outcome(trans, values) == _outcome(lambda v: dec(enc(v)), values)


def test_transcode_of_a_heartbeat_state_name_and_of_ints_is_decode_of_encode():
    _, enc, dec, trans = CODEC.message_functions("HEARTBEAT_GYRO")
    for state in ("operational", "pre_operational", 5, 5.0, 127, 128, -1):
        if isinstance(state, str) and state not in CODEC.choices("HEARTBEAT_GYRO", "state").values():
            continue
        assert _outcome(trans, {"state": state}) == _outcome(lambda v: dec(enc(v)), {"state": state})
    _, enc, dec, trans = CODEC.message_functions("THR_SETPOINT_PORT")
    for step in (0, 65535, 65536, -1, 7.5):
        sig = {"thrust_setpoint_N": 1, "step": step}
        assert _outcome(trans, sig) == _outcome(lambda v: dec(enc(v)), sig)


@settings(max_examples=2000, deadline=None)
@given(st.sampled_from(MESSAGES), st.data())
def test_decode_of_random_payload_matches_cantools_or_is_out_of_range(name, data):
    msg = DB.get_message_by_name(name)
    payload = data.draw(st.binary(min_size=msg.length, max_size=msg.length))
    ref = msg.decode(payload, decode_choices=False, allow_excess=False)
    in_range = all(s.minimum - s.scale * 1e-6 <= ref[s.name] <= s.maximum + s.scale * 1e-6 for s in msg.signals)
    if in_range:
        assert CODEC.decode(msg.frame_id, payload) == (name, ref)
        assert CODEC.encode(name, ref) == bytes(b if i in _signal_bytes(msg) else 0 for i, b in enumerate(payload))
    else:
        with pytest.raises(FrameError) as err:
            CODEC.decode(msg.frame_id, payload)
        assert err.value.kind == "out_of_range"


def _signal_bytes(msg):
    return {b for s in msg.signals for b in range(s.start // 8, s.start // 8 + s.length // 8)}


# --------------------------------------------------------------------------- concrete values and rejects


def test_concrete_quantisation():
    b = CODEC.encode("PRESSURE_DEPTH", {"depth_m": 2.02, "heave_velocity_m_s": -0.126, "step": 65535})
    assert b == bytes([40, 0, 0xF3, 0xFF, 0xFF, 0xFF])  # 2.02/0.05 = 40.4 -> 40; -12.6 -> -13
    assert CODEC.decode(0x187, b) == ("PRESSURE_DEPTH", {"depth_m": 2.0, "heave_velocity_m_s": -0.13, "step": 65535})
    q = CODEC.quantise(
        "HMR3000_ATTITUDE", {"heading_rad": 2 * math.pi, "pitch_rad": 0.0, "roll_rad": -math.pi, "step": 1}
    )
    assert q["heading_rad"] == pytest.approx(2 * math.pi) and q["roll_rad"] == pytest.approx(-math.pi)
    # a rounding tie goes to even, as in cantools (round()): 0.025 N is 2.5 quanta -> 2
    assert CODEC.encode("THR_SETPOINT_PORT", {"thrust_setpoint_N": 0.125, "step": 0})[:2] == (12).to_bytes(2, "little")
    assert CODEC.encode("HEARTBEAT_WORLD", {"state": "operational"}) == b"\x05"
    assert CODEC.encode("EMCY_GYRO", {"error_code": 0x1000, "error_register": 1, "fault_bits": 2, "step": 9}) == bytes(
        [0x00, 0x10, 1, 2, 9, 0, 0, 0]
    )


def test_strict_decode_rejects():
    good = CODEC.encode("GYRO_RATES", {"roll_rate_rad_s": 0, "pitch_rate_rad_s": 0, "yaw_rate_rad_s": 0, "step": 0})
    cases = [
        (0x185, good + b"\x00", "bad_dlc", "expected DLC 8, got 9"),
        (0x185, good[:5], "bad_dlc", "expected DLC 8, got 5"),
        (0x185, b"", "bad_dlc", "got 0"),
        (0x7FF, good, "unknown_id", "0x7FF"),
        (0x187, (2000).to_bytes(2, "little", signed=True) + b"\0\0\0\0", "out_of_range", "depth_m raw 2000"),
        (0x181, bytes([0, 0, 0, 0, 0, 0x10, 0, 0]), "out_of_range", "fault_bits raw 16"),
        (0x701, b"\x80", "out_of_range", "state raw 128"),
        (0x186, (3601).to_bytes(2, "little") + bytes(6), "out_of_range", "heading_rad raw 3601"),
    ]
    counter = BadFrameCounter()
    for fid, data, kind, text in cases:
        with pytest.raises(FrameError) as err:
            CODEC.decode(fid, data)
        assert err.value.kind == kind and text in str(err.value), str(err.value)
        counter.count(err.value)
    # cantools' database-level decode accepts the too-long frame; ours does not
    assert DB.decode_message(0x185, good + b"\x00")["step"] == 0
    assert counter.as_dict() == {"unknown_id": 1, "bad_dlc": 3, "out_of_range": 4}
    assert counter.total == 8


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf"), 100.02, -100.02])
def test_encode_rejects_nan_inf_out_of_range_naming_everything(value):
    with pytest.raises(FrameError) as err:
        CODEC.encode("THR_SETPOINT_VFWD", {"thrust_setpoint_N": value, "step": 1})
    text = str(err.value)
    assert "THR_SETPOINT_VFWD" in text and "thrust_setpoint_N" in text and "[-100.0, 100.0]" in text
    assert ("NaN" if math.isnan(value) else repr(value)) in text


def test_encode_missing_signal_and_unknown_message():
    with pytest.raises(FrameError, match="missing signal 'step'"):
        CODEC.encode("THR_SETPOINT_PORT", {"thrust_setpoint_N": 1.0})
    with pytest.raises(FrameError, match="expected a message name in"):
        CODEC.encode("NOPE", {})


def test_generated_code_is_compiled_once_per_message():
    # speed comes from straight-line code around one struct.Struct per message (not timed here)
    spec = CODEC._by_name["GYRO_RATES"]
    assert spec.struct.format == "<hhhH" and spec.struct.size == 8
    assert CODEC._by_name["PRESSURE_DEPTH"].struct.format == "<hhH"
    assert CODEC._by_name["EMCY_GYRO"].struct.format == "<HBBHxx"


# --------------------------------------------------------------------------- the DBC's cached description


def test_cached_description_equals_a_fresh_cantools_parse_of_the_dbc():
    path = default_dbc_path()
    CanCodec()  # writes the cache when there is none
    stored = json.loads(dbc_description.cache_path(path).read_text())
    assert stored["dbc_sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert stored["description"] == dbc_description.parse(path)
    assert dbc_description.load(path) == dbc_description.parse(path)


def test_a_changed_dbc_is_parsed_again_not_served_from_its_cache(tmp_path):
    dbc = tmp_path / "snorkel.dbc"
    dbc.write_bytes(default_dbc_path().read_bytes())
    first = CanCodec(dbc)
    assert dbc_description.cache_path(dbc).exists()
    assert first.signal_scale("THR_SETPOINT_PORT", "thrust_setpoint_N") == 0.01
    text = dbc.read_text()
    old = "SG_ thrust_setpoint_N : 0|16@1- (0.01,0)"
    assert old in text
    dbc.write_text(text.replace(old, "SG_ thrust_setpoint_N : 0|16@1- (0.02,0)"))
    again = CanCodec(dbc)
    assert again.signal_scale("THR_SETPOINT_PORT", "thrust_setpoint_N") == 0.02
    assert again.encode("THR_SETPOINT_PORT", {"thrust_setpoint_N": 1.0, "step": 0}) != first.encode(
        "THR_SETPOINT_PORT", {"thrust_setpoint_N": 1.0, "step": 0}
    )
    assert json.loads(dbc_description.cache_path(dbc).read_text())["description"] == dbc_description.parse(dbc)


def test_a_cache_file_that_is_not_ours_is_ignored(tmp_path):
    dbc = tmp_path / "snorkel.dbc"
    dbc.write_bytes(default_dbc_path().read_bytes())
    cache = dbc_description.cache_path(dbc)
    cache.parent.mkdir()
    cache.write_text("not json")
    assert CanCodec(dbc).message_names() == CODEC.message_names()
    assert json.loads(cache.read_text())["description"] == dbc_description.parse(dbc)


# --------------------------------------------------------------------------- bus load


def test_frame_bits_worst_case_stuffing():
    assert [frame_bits(n) for n in (0, 1, 4, 6, 8)] == [55, 65, 95, 115, 135]
    assert frame_bits(8, worst_case_stuffing=False) == 111


def test_bus_load_of_the_dbc():
    # per second: 8-byte frames at 10/s: SYNC, 4 status, gyro, DVL = 7 -> 70; HMR3000 at 20/s -> 20
    # 4-byte setpoints 40/s; 6-byte pressure 10/s; 1-byte heartbeats 10 nodes x 10/s = 100
    expected_bits = 90 * 135 + 40 * 95 + 10 * 115 + 100 * 65
    assert CODEC.bus_load_percent() == pytest.approx(100 * expected_bits / 500_000)
    assert bus_load_percent({"GYRO_RATES": 1000}, 500_000) == pytest.approx(27.0)
    assert bus_load_percent({0x185: 1000, 0x7FF: 1000}, 1_000_000) == pytest.approx(27.0)  # unknown id: 8 bytes
