"""Sensor models of Table 2 (pure physics of the sensors; the HCS12 node logic is in drivers/).

Each model turns the true state into the physical value its board would read, with noise and
bias; quantisation to Table 2's precision happens in the CAN encoding (configs/can/snorkel.dbc),
as on the real boards. The pressure node differentiates its own *quantised* depth, so it gets
the DBC quantiser injected. Deterministic per seed: every model draws from its own stream.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from hil.config import SensorsConfig

DEG = math.pi / 180.0
TWO_PI = 2.0 * math.pi


class Noise:
    """Standard-normal stream, drawn in blocks (fast, reproducible per seed)."""

    def __init__(self, seed_seq: np.random.SeedSequence, block: int = 4096):
        self._rng = np.random.Generator(np.random.PCG64(seed_seq))
        self._block = block
        self._buf: list[float] = []
        self._i = 0

    def __call__(self) -> float:
        if self._i >= len(self._buf):
            self._buf = self._rng.standard_normal(self._block).tolist()
            self._i = 0
        x = self._buf[self._i]
        self._i += 1
        return x

    def take(self, n: int) -> list[float]:
        """The next n draws, in order: the same numbers as n calls."""
        i = self._i
        if i + n <= len(self._buf):
            self._i = i + n
            return self._buf[i : i + n]
        return [self() for _ in range(n)]


class GyroModel:
    """ENV-05D rate gyros: white noise, a power-up offset nulled on line from `nulling_samples`
    readings at rest (imperfectly: the mean of noisy samples), and a slow offset random walk."""

    def __init__(self, cfg: SensorsConfig, noise: Noise, period_s: float):
        g = cfg.gyro
        self.noise = noise
        self.sigma = g.noise_std_deg_s * DEG
        self.walk = g.bias_walk_deg_s_per_sqrt_s * DEG * math.sqrt(period_s)
        self.bias = [g.bias_initial_std_deg_s * DEG * noise() for _ in range(3)]
        n = g.nulling_samples
        self.null = [b + self.sigma * sum(noise() for _ in range(n)) / n for b in self.bias]
        self.extra_bias = [0.0, 0.0, 0.0]

    def read(self, rates_rad_s: tuple[float, float, float]) -> tuple[float, float, float]:
        draws = self.noise.take(6)  # per axis: its bias walk, then its white noise
        bias, walk, sigma = self.bias, self.walk, self.sigma
        out = []
        for i, w in enumerate(rates_rad_s):
            bias[i] += walk * draws[2 * i]
            out.append(w + bias[i] - self.null[i] + self.extra_bias[i] + sigma * draws[2 * i + 1])
        return out[0], out[1], out[2]

    @property
    def residual_bias_rad_s(self) -> tuple[float, ...]:
        return tuple(b - n for b, n in zip(self.bias, self.null))


class HmrModel:
    """HMR3000 heading, pitch, roll (rad): white noise; heading in [0, 2 pi)."""

    #: signals the compass wraps (its firmware reports heading modulo a turn), whatever is added to them
    WRAPPED = (("HMR3000_ATTITUDE", "heading_rad"),)

    def __init__(self, cfg: SensorsConfig, noise: Noise):
        self.noise = noise
        self.sigma = cfg.hmr3000.noise_std_deg * DEG

    def read(self, heading_rad: float, pitch_rad: float = 0.0, roll_rad: float = 0.0) -> tuple[float, float, float]:
        nh, np_, nr = self.noise.take(3)
        h = math.fmod(heading_rad + self.sigma * nh, TWO_PI)
        if h < 0.0:
            h += TWO_PI
        return h, pitch_rad + self.sigma * np_, roll_rad + self.sigma * nr


class PressureModel:
    """600 kPa depth sensor; heave velocity from an alpha-beta filter of the node's quantised
    depth (a raw difference of 5 cm steps at 10 Hz would be 0.5 m/s of noise: Table 2 says 1 cm/s)."""

    def __init__(
        self,
        cfg: SensorsConfig,
        noise: Noise,
        period_s: float,
        quantise_depth: Callable[[float], float],
        noise_scale: float = 1.0,
        initial_depth_m: float = 0.0,
    ):
        p = cfg.pressure
        self.noise = noise
        self.sigma = p.noise_std_m * noise_scale
        self.dt = period_s
        self.alpha, self.beta = p.alpha, p.beta
        self.quantise = quantise_depth
        self.d_hat = quantise_depth(initial_depth_m)
        self.v_hat = 0.0

    def read(self, depth_m: float) -> tuple[float, float]:
        dq = self.quantise(depth_m + self.sigma * self.noise())
        pred = self.d_hat + self.dt * self.v_hat
        res = dq - pred
        self.d_hat = pred + self.alpha * res
        self.v_hat += (self.beta / self.dt) * res
        return dq, self.v_hat


class DvlModel:
    """Sontek DVL body velocities (m/s), white noise."""

    def __init__(self, cfg: SensorsConfig, noise: Noise):
        self.noise = noise
        self.sigma = cfg.dvl.noise_std_m_s

    def read(self, u: float, v: float, w: float) -> tuple[float, float, float]:
        s = self.sigma
        nu, nv, nw = self.noise.take(3)
        return u + s * nu, v + s * nv, w + s * nw
