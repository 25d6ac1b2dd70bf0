"""`perf --suite core`: the vehicle's own control call and the in-process real-time factor (issue 2).

    afsm_step_us_p50 / _p99   Autopilot.step with all three DOFs under AFSM, fresh SensorValues
                              every call (so no cache of the last input can help), microseconds
    pi_step_us_p50 / _p99     the same call with all three DOFs under PI (the baseline)
    afsm_vs_pi_p99_ratio      afsm_step_us_p99 / pi_step_us_p99
    inproc_realtime_factor    160 s of paper-5.1-square (yaw AFSM) / wall time of run_inproc

A benchmark, not a timed test: the numbers depend on the machine. Everything inside one budget
(default 30 s): the step loops stop at their share of it even if not all calls are done.
"""
from __future__ import annotations

import math
import time

import numpy as np

from hil.autopilot import Autopilot, SensorValues
from hil.config import DOFS, load_controllers, load_scenario, load_thrusters, load_vehicle
from hil.thrusters import Allocation

SCENARIO = "paper-5.1-square"


def _fresh_inputs(n: int, seed: int) -> list[SensorValues]:
    """n sensor readings inside (and a little beyond) the fuzzy sets' ranges, drawn up front."""
    rng = np.random.default_rng(seed)
    u, v, w = rng.uniform(-0.6, 0.6, n), rng.uniform(-0.4, 0.4, n), rng.uniform(-0.4, 0.4, n)
    r = rng.uniform(-0.8, 0.8, n)
    head = rng.uniform(0.0, 2.0 * math.pi, n)
    depth = rng.uniform(0.5, 1.5, n)
    return [SensorValues(yaw_rate_rad_s=float(r[i]), heading_rad=float(head[i]), depth_m=float(depth[i]),
                         heave_velocity_m_s=float(w[i]), surge_m_s=float(u[i]), sway_m_s=float(v[i]),
                         dvl_heave_m_s=float(w[i])) for i in range(n)]


def _pilot(controller: str) -> Autopilot:
    sc = load_scenario(SCENARIO)
    refs = {d: sc.reference_for(d) for d in DOFS}
    return Autopilot(load_controllers(), load_vehicle().nominal, Allocation.from_config(load_thrusters()),
                     {d: controller for d in DOFS}, refs, SensorValues(depth_m=1.0))


def time_steps(controller: str, n: int = 20_000, budget_s: float = 8.0, seed: int = 0) -> np.ndarray:
    """Wall time (us) of each of up to n Autopilot.step calls with fresh inputs, within budget_s."""
    pilot = _pilot(controller)
    inputs = _fresh_inputs(n, seed)
    dt = pilot.dt
    for k in range(min(200, n)):            # warm up (imports, allocator, branch caches)
        pilot.step(k * dt, inputs[k])
    pilot = _pilot(controller)
    out = np.empty(n)
    clock = time.perf_counter_ns
    deadline = time.perf_counter() + budget_s
    step = pilot.step
    i = 0
    for i in range(n):
        s = inputs[i]
        t0 = clock()
        step(i * dt, s)
        out[i] = clock() - t0
        if (i & 255) == 255 and time.perf_counter() > deadline:
            i += 1
            return out[:i] * 1e-3
    return out * 1e-3


def realtime_factor(repeats: int = 2) -> tuple[float, float]:
    """(sim_s / best wall_s, sim_s) of run_inproc on the paper scenario with yaw under AFSM."""
    from hil.runner import Bench, run_inproc

    best = math.inf
    sim_s = 0.0
    for _ in range(repeats):
        bench = Bench.load(SCENARIO, "yaw=afsm")
        sim_s = bench.n_steps * bench.ctrl.control_period_s
        t0 = time.perf_counter()
        run_inproc(bench)
        best = min(best, time.perf_counter() - t0)
    return sim_s / best, sim_s


def run(budget_s: float = 30.0) -> dict[str, float]:
    """The core suite's JSON keys (see module docstring)."""
    t_start = time.perf_counter()
    afsm = time_steps("afsm", budget_s=0.3 * budget_s)
    pi = time_steps("pi", budget_s=0.15 * budget_s)
    left = budget_s - (time.perf_counter() - t_start)
    rtf, sim_s = realtime_factor(repeats=2 if left > 8.0 else 1)
    a50, a99 = (float(x) for x in np.percentile(afsm, [50, 99]))
    p50, p99 = (float(x) for x in np.percentile(pi, [50, 99]))
    return {
        "afsm_step_us_p50": a50,
        "afsm_step_us_p99": a99,
        "pi_step_us_p50": p50,
        "pi_step_us_p99": p99,
        "afsm_vs_pi_p99_ratio": a99 / p99,
        "afsm_step_calls": int(afsm.size),
        "pi_step_calls": int(pi.size),
        "inproc_realtime_factor": rtf,
        "inproc_sim_s": sim_s,
        "core_wall_s": time.perf_counter() - t_start,
    }
