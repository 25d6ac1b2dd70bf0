"""The compiled plant kernel (hil/kernel/plant_rk4.py) against the clear plant (hil/plant.py).

On random states, propeller speeds and commands, for both Coriolis forms and with the tank's
surface, floor and wall in reach, n kernel sub-steps agree with n calls of plant.step within
1e-12 relative (absolute floor 1e-15): state, propeller speeds, contact flags, surge distance.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hil import plant as P
from hil.config import load_plant, load_thrusters, load_vehicle
from hil.kernel.plant_rk4 import PARAMS, integrate, pack

VEH, THR = load_vehicle(), load_thrusters()
REL, ABS = 1e-12, 1e-15


def _close(a, b) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return bool(np.all(np.abs(a - b) <= np.maximum(REL * np.abs(b), ABS)))


def _params(profile: str, skew: bool) -> P.PlantParams:
    return dataclasses.replace(P.PlantParams.build(VEH, load_plant(profile), THR), skew=skew)


def test_pack_follows_the_params_order():
    p = _params("tank", True)
    packed = pack(p)
    assert len(packed) == len(PARAMS)
    assert packed[PARAMS.index("m_v")] == p.m_v and packed[PARAMS.index("current_e")] == p.current_tank_m_s[1]
    assert packed[PARAMS.index("skew")] == 1.0 and pack(_params("tank", False))[PARAMS.index("skew")] == 0.0


@pytest.mark.parametrize("profile,skew", [("tank", True), ("tank", False), ("nominal", True)])
def test_kernel_substeps_agree_with_plant_step_on_random_states(profile, skew):
    p = _params(profile, skew)
    packed = pack(p)
    rng = np.random.default_rng(13)
    contacts = 0
    for _ in range(300):
        u, v, w, r = rng.uniform(-1.5, 1.5, 4)
        x, y = rng.uniform(-0.9, 0.9, 2)  # some start beyond the wall radius
        depth = rng.uniform(0.0, 2.1)  # some above the surface / below the floor
        psi = rng.uniform(-10.0, 10.0)
        om = tuple(float(o) for o in rng.uniform(-300.0, 300.0, 4))
        cmd = tuple(float(o) for o in rng.uniform(-300.0, 300.0, 4))
        dt = float(rng.choice([0.01, 0.005, 0.02]))
        n = int(rng.integers(1, 11))
        st = P.PlantState(float(u), float(v), float(w), float(r), float(x), float(y), float(depth), float(psi), om)
        dist, flags = 0.25, [False, False, False]
        for _k in range(n):
            st, c = P.step(p, st, cmd, dt)
            dist += dt * st.u
            flags = [a or b for a, b in zip(flags, c)]
        s, om_k, c_s, c_f, c_w, dist_k = integrate(
            packed,
            tuple(st0 := (float(u), float(v), float(w), float(r), float(x), float(y), float(depth), float(psi))),
            om,
            cmd,
            dt,
            n,
            0.25,
        )
        assert _close(s, st[:8]), (s, st)
        assert _close(om_k, st.omega)
        assert [c_s, c_f, c_w] == flags
        assert _close([dist_k], [dist])
        contacts += any(flags)
        assert st0[0] == float(u)  # inputs untouched
    assert contacts > 30  # the contact branches were exercised
