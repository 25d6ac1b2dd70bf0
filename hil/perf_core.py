"""`perf --suite core`: the vehicle's own control call and the in-process real-time factor (issues 2, 13).

    afsm_step_us_p50 / _p99   Autopilot.step with all three DOFs under AFSM, fresh SensorValues
                              every call (so no cache of the last input can help), microseconds
    pi_step_us_p50 / _p99     the same call with all three DOFs under PI (a baseline)
    afsm_vs_pi_p99_ratio      afsm_step_us_p99 / pi_step_us_p99
    inproc_realtime_factor    160 s of paper-5.1-square (yaw AFSM) / wall time of run_inproc (best of 5
                              runs after a warm-up): world, sensors, nodes, DBC encode/decode (the codec
                              itself is built once per process and DBC), vehicle and record included,
                              one core
    <figure>_baseline         afsm_step_us_p50/_p99 and inproc_realtime_factor with the kernels as
                              plain Python (the same source under NUMBA_DISABLE_JIT=1, in a child
                              process of this run): what the compiled kernels buy

A benchmark, not a timed test: the numbers depend on the machine. Every loop runs its full count
(perf stops a suite that overruns its budget and reports it, rather than keep partial figures).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time

import numpy as np

from hil.autopilot import Autopilot, SensorValues
from hil.config import DOFS, load_controllers, load_scenario, load_thrusters, load_vehicle
from hil.thrusters import Allocation

SCENARIO = "paper-5.1-square"
CALLS = 20_000


def _fresh_inputs(n: int, seed: int) -> list[SensorValues]:
    """n sensor readings inside (and a little beyond) the fuzzy sets' ranges, drawn up front."""
    rng = np.random.default_rng(seed)
    u, v, w = rng.uniform(-0.6, 0.6, n), rng.uniform(-0.4, 0.4, n), rng.uniform(-0.4, 0.4, n)
    r = rng.uniform(-0.8, 0.8, n)
    head = rng.uniform(0.0, 2.0 * math.pi, n)
    depth = rng.uniform(0.5, 1.5, n)
    return [
        SensorValues(
            yaw_rate_rad_s=float(r[i]),
            heading_rad=float(head[i]),
            depth_m=float(depth[i]),
            heave_velocity_m_s=float(w[i]),
            surge_m_s=float(u[i]),
            sway_m_s=float(v[i]),
            dvl_heave_m_s=float(w[i]),
        )
        for i in range(n)
    ]


def _pilot(controller: str) -> Autopilot:
    sc = load_scenario(SCENARIO)
    refs = {d: sc.reference_for(d) for d in DOFS}
    return Autopilot(
        load_controllers(),
        load_vehicle().nominal,
        Allocation.from_config(load_thrusters()),
        {d: controller for d in DOFS},
        refs,
        SensorValues(depth_m=1.0),
    )


def time_steps(controller: str, n: int = CALLS, seed: int = 0) -> np.ndarray:
    """Wall time (us) of each of n Autopilot.step calls with fresh inputs (after a warm-up)."""
    pilot = _pilot(controller)
    inputs = _fresh_inputs(n, seed)
    dt = pilot.dt
    for k in range(min(200, n)):  # warm up (imports, kernels, allocator, branch caches)
        pilot.step(k * dt, inputs[k])
    pilot = _pilot(controller)
    out = np.empty(n)
    clock = time.perf_counter_ns
    step = pilot.step
    for i in range(n):
        s = inputs[i]
        t0 = clock()
        step(i * dt, s)
        out[i] = clock() - t0
    return out * 1e-3


def realtime_factor(repeats: int = 3) -> tuple[float, float]:
    """(sim_s / best wall_s, sim_s) of run_inproc on the paper scenario with yaw under AFSM."""
    from hil.runner import Bench, run_inproc

    run_inproc(Bench.load(SCENARIO, "yaw=afsm"))  # warm-up: kernels loaded, configs cached
    best = math.inf
    sim_s = 0.0
    for _ in range(repeats):
        bench = Bench.load(SCENARIO, "yaw=afsm")
        sim_s = bench.n_steps * bench.ctrl.control_period_s
        t0 = time.perf_counter()
        run_inproc(bench)
        best = min(best, time.perf_counter() - t0)
    return sim_s / best, sim_s


def _figures(calls: int, repeats: int) -> dict[str, float]:
    afsm = time_steps("afsm", calls)
    rtf, sim_s = realtime_factor(repeats)
    a50, a99 = (float(x) for x in np.percentile(afsm, [50, 99]))
    return {
        "afsm_step_us_p50": a50,
        "afsm_step_us_p99": a99,
        "inproc_realtime_factor": rtf,
        "inproc_sim_s": sim_s,
        "afsm_step_calls": int(afsm.size),
    }


def plain_python_figures(calls: int = 5_000, repeats: int = 1) -> dict[str, float]:
    """_figures in a child process with numba's JIT disabled: the kernels' source as plain Python."""
    p = subprocess.run(
        [sys.executable, "-m", "hil.perf_core", "--plain", str(calls), str(repeats)],
        capture_output=True,
        text=True,
        env=dict(os.environ, NUMBA_DISABLE_JIT="1"),
        timeout=120,
    )
    if p.returncode != 0:
        raise RuntimeError(f"perf core: the plain-Python baseline failed ({p.returncode}): {p.stderr.strip()[-500:]}")
    return json.loads(p.stdout)


def run() -> dict[str, float]:
    """The core suite's JSON keys (see module docstring)."""
    t_start = time.perf_counter()
    out = _figures(CALLS, 5)  # best of 5: a run is ~0.17 s, other sessions' load shows as wall time
    pi = time_steps("pi")
    p50, p99 = (float(x) for x in np.percentile(pi, [50, 99]))
    plain = plain_python_figures()
    out.update(
        {
            "pi_step_us_p50": p50,
            "pi_step_us_p99": p99,
            "afsm_vs_pi_p99_ratio": out["afsm_step_us_p99"] / p99,
            "pi_step_calls": int(pi.size),
            "afsm_step_us_p50_baseline": plain["afsm_step_us_p50"],
            "afsm_step_us_p99_baseline": plain["afsm_step_us_p99"],
            "inproc_realtime_factor_baseline": plain["inproc_realtime_factor"],
            "core_wall_s": time.perf_counter() - t_start,
        }
    )
    return out


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--plain":
        from hil.kernel import JIT_DISABLED

        if not JIT_DISABLED:
            sys.exit("hil.perf_core --plain: run with NUMBA_DISABLE_JIT=1")
        print(json.dumps(_figures(int(sys.argv[2]), int(sys.argv[3]))))
    else:
        print(json.dumps(run(), indent=2))
