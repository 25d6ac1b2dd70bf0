"""Plant (eq. 2, Fossen's skew-symmetric Coriolis), tank bounds and heading wrap."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil import plant as P
from hil.config import TruthProfile, load_plant, load_thrusters, load_vehicle

VEH, THR = load_vehicle(), load_thrusters()
TANK = P.PlantParams.build(VEH, load_plant("tank"), THR)
CLEAN = P.PlantParams.build(VEH, TruthProfile(tether_drag_N_per_m_s=0.0, advance_speed_loss=0.0), THR)
OPEN_WATER = dataclasses.replace(CLEAN, centre_radius_max_m=1e9, depth_min_m=-1e9, depth_max_m=1e9)
DT = 0.01

vel = st.floats(-3.0, 3.0, allow_nan=False)


def _omega_for(thrust_N: float, p: P.PlantParams) -> float:
    return math.copysign(math.sqrt(abs(thrust_N) / p.c_t), thrust_N)


def _run(p, state, omega, seconds):
    contacts = []
    for _ in range(int(round(seconds / DT))):
        state, c = P.step(p, state, omega, DT)
        contacts.append(c)
    return state, contacts


@settings(max_examples=500, deadline=None)
@given(u=vel, v=vel, w=vel, r=vel, profile=st.sampled_from(["tank", "nominal"]))
def test_skew_symmetric_coriolis_does_no_work(u, v, w, r, profile):
    p = P.PlantParams.build(VEH, load_plant(profile), THR)
    c = P.coriolis(p, u, v, w, r)
    power = u * c[0] + v * c[1] + w * c[2] + r * c[3]
    scale = max(p.m_u, p.m_v) * (abs(u) + abs(v) + abs(r)) ** 3 + 1e-300
    assert abs(power) <= 1e-14 * scale


def _coast(p, u, v, w, r, steps=300):
    """Largest relative step-to-step increase of kinetic energy with zero thrust."""
    s = P.PlantState(u=u, v=v, w=w, r=r, depth=1.0)
    e_prev, worst = P.kinetic_energy_J(p, s), 0.0
    for _ in range(steps):
        s, _c = P.step(p, s, (0.0, 0.0, 0.0, 0.0), DT)
        e = P.kinetic_energy_J(p, s)
        worst = max(worst, (e - e_prev) / max(e_prev, 1e-300))
        e_prev = e
    return worst, e_prev


@settings(max_examples=40, deadline=None)
@given(u=vel, v=vel, w=vel, r=vel, profile=st.sampled_from(["tank", "nominal"]))
def test_coast_down_kinetic_energy_never_increases_in_open_water(u, v, w, r, profile):
    p = P.PlantParams.build(VEH, load_plant(profile), THR)
    p = dataclasses.replace(p, centre_radius_max_m=1e9, depth_min_m=-1e9, depth_max_m=1e9)
    worst, e_end = _coast(p, u, v, w, r)
    assert worst <= 1e-12
    e0 = P.kinetic_energy_J(p, P.PlantState(u=u, v=v, w=w, r=r))
    assert e_end <= e0
    if max(abs(u), abs(v), abs(w), abs(r)) > 1e-3:  # drag measurably dissipates in 3 s
        assert e_end < e0 * (1 - 1e-6)


def test_coast_down_kinetic_energy_never_increases_against_the_wall():
    worst, _ = _coast(P.PlantParams.build(VEH, load_plant("nominal"), THR), 0.5, 1.0, 0.0, 0.0)
    assert worst <= 1e-12


@pytest.mark.parametrize("tau_N", [4.0, 10.0, 30.0])
def test_steady_surge_speed_is_sqrt_tau_over_x(tau_N):
    om = _omega_for(tau_N / 2, OPEN_WATER)
    s0 = P.PlantState(omega=(om, om, 0.0, 0.0))
    s, _ = _run(OPEN_WATER, s0, (om, om, 0.0, 0.0), 60.0)
    np.testing.assert_allclose(s.u, math.sqrt(tau_N / OPEN_WATER.x_u), rtol=1e-6)
    assert abs(s.r) < 1e-12 and abs(s.v) < 1e-12


def test_steady_surge_speed_with_tether_solves_x_u2_plus_k_u_equals_tau():
    p = dataclasses.replace(
        P.PlantParams.build(VEH, TruthProfile(tether_drag_N_per_m_s=2.0), THR), centre_radius_max_m=1e9
    )
    tau = 10.0
    om = _omega_for(tau / 2, p)
    s, _ = _run(p, P.PlantState(omega=(om, om, 0.0, 0.0)), (om, om, 0.0, 0.0), 60.0)
    k, x = p.tether_N_per_m_s, p.x_u
    expected = (-k + math.sqrt(k * k + 4 * x * tau)) / (2 * x)
    np.testing.assert_allclose(s.u, expected, rtol=1e-6)
    assert s.u < math.sqrt(tau / x)


def test_steady_yaw_rate_is_sqrt_moment_over_x_r():
    p = CLEAN
    n_moment = 0.5  # N m from differential thrust
    t = n_moment / (2 * p.lever_arm_m)
    om_p, om_s = _omega_for(t, p), _omega_for(-t, p)
    s, contacts = _run(p, P.PlantState(depth=1.0, omega=(om_p, om_s, 0.0, 0.0)), (om_p, om_s, 0.0, 0.0), 60.0)
    np.testing.assert_allclose(s.r, math.sqrt(n_moment / p.x_r), rtol=1e-6)
    assert not any(c.any() for c in contacts)


def test_wall_bounds_the_vehicle_and_contact_is_reported():
    om = THR.limits.prop_speed_max_rad_s
    s, contacts = _run(TANK, P.PlantState(depth=1.0), (om, om, 0.0, 0.0), 10.0)
    assert any(c.wall for c in contacts)
    assert math.hypot(s.x, s.y) <= TANK.centre_radius_max_m + 1e-12
    np.testing.assert_allclose(math.hypot(s.x, s.y), TANK.centre_radius_max_m, rtol=1e-9)
    # pressed against the wall, the radial (here surge) speed is gone
    assert abs(s.u) < 1e-9


@pytest.mark.parametrize("direction,attr,bound", [(1.0, "floor", "depth_max_m"), (-1.0, "surface", "depth_min_m")])
def test_floor_and_surface_bound_the_depth_and_contact_is_reported(direction, attr, bound):
    om = direction * THR.limits.prop_speed_max_rad_s
    s, contacts = _run(TANK, P.PlantState(depth=1.0), (0.0, 0.0, om, om), 20.0)
    assert any(getattr(c, attr) for c in contacts)
    assert TANK.depth_min_m <= s.depth <= TANK.depth_max_m
    assert s.depth == getattr(TANK, bound)
    assert direction * s.w <= 0.0  # no velocity into the bound


def test_no_contact_reported_when_holding_still_mid_tank():
    _, contacts = _run(TANK, P.PlantState(depth=1.0), (0.0, 0.0, 0.0, 0.0), 2.0)
    assert not any(c.any() for c in contacts)


@settings(max_examples=1000, deadline=None)
@given(a=st.floats(-1e6, 1e6, allow_nan=False))
def test_heading_wraps_to_minus_pi_exclusive_pi_inclusive(a):
    w = P.wrap_angle(a)
    assert -math.pi < w <= math.pi
    assert abs(math.remainder(a - w, 2 * math.pi)) <= 1e-9 * max(1.0, abs(a))


@pytest.mark.parametrize(
    "a,expected",
    [
        (math.pi, math.pi),
        (-math.pi, math.pi),
        (3 * math.pi, math.pi),
        (0.0, 0.0),
        (2 * math.pi + 0.1, 0.1),
        (-0.1, -0.1),
    ],
)
def test_heading_wrap_values(a, expected):
    np.testing.assert_allclose(P.wrap_angle(a), expected, atol=1e-12)
    np.testing.assert_allclose(P.PlantState(psi=a).heading_rad, expected, atol=1e-12)
