"""A faulted board sends what its frame can carry (hil/world.py board_output): a bias or extra
noise on the compass heading wraps it into [0, 2 pi], any other signal saturates at its DBC range.
Before, a 30-minute soak's bias fault on a heading near 2 pi gave a frame the world could not
encode ('cannot encode HMR3000_ATTITUDE.heading_rad ... got 6.33') and the world stopped."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.can_codec import CanCodec
from hil.runner import Bench
from hil.world import board_output

CODEC = CanCodec()
TWO_PI = 2 * math.pi


def _frames(world, steps: int) -> list:
    out = list(world.start())
    for _ in range(steps):
        out += world.advance()
    return out


@pytest.mark.parametrize("bias", [7.0, -0.3, 3.0 * TWO_PI + 0.01])
def test_a_heading_bias_wraps_and_every_frame_encodes(bias):
    bench = Bench.load("paper-5.1-square", "yaw=pi")
    ref, faulted = bench.make_world(CODEC), bench.make_world(CODEC)
    faulted.inject("hmr3000", "bias", bias)
    a, b = _frames(ref, 30), _frames(faulted, 30)
    for name, sig in b:
        CODEC.encode(name, sig)  # raises FrameError on anything the DBC cannot carry
    ha = [s["heading_rad"] for n, s in a if n == "HMR3000_ATTITUDE"]
    hb = [s["heading_rad"] for n, s in b if n == "HMR3000_ATTITUDE"]
    assert len(ha) == len(hb) > 10
    for x, y in zip(ha, hb):  # a bias draws no noise: same sensor noise in both worlds
        assert 0.0 <= y < TWO_PI
        assert math.isclose(y, (x + bias) % TWO_PI, abs_tol=1e-9), (x, y)


def test_a_depth_bias_beyond_the_range_saturates_at_its_end():
    bench = Bench.load("paper-5.1-square", "yaw=pi")
    world = bench.make_world(CODEC)
    world.inject("pressure", "bias", 1e4)
    depths = [s["depth_m"] for n, s in _frames(world, 10) if n == "PRESSURE_DEPTH"]
    assert depths and all(d == CODEC.signal_range("PRESSURE_DEPTH", "depth_m")[1] for d in depths)


MESSAGES = [m for m in CODEC.message_names() if m.startswith(("HMR3000", "PRESSURE", "GYRO", "DVL", "THR_STATUS"))]


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(MESSAGES), st.data())
def test_every_fitted_value_is_inside_its_dbc_range(message, data):
    fit = board_output(CODEC)
    sig = {
        s: data.draw(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False), label=s)
        for s in CODEC.signal_names(message)
    }
    out = fit(message, sig)
    for s, v in out.items():
        lo, hi = CODEC.signal_range(message, s)
        assert lo <= v <= hi, (s, sig[s], v)
        if lo <= sig[s] <= hi and (message, s) != ("HMR3000_ATTITUDE", "heading_rad"):
            assert v == sig[s]  # in range: unchanged
