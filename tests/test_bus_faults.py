"""Injected node faults over the bus, in lockstep (every timer on simulated time: deterministic).

Each case runs `snorkel-hil vehicle --health-json` and `snorkel-hil world` (fault schedule from a
configs/scenarios/fault-*.toml or `--fault`) as processes on one bus and checks, step by step,
what the vehicle says about every node and what it does (hil/health.py, docs/can.md):

- silence (each sensor board, one thruster): `ok` while the last frame is <= 3 periods old,
  `stale` from exactly 3 missed periods (at + 0.3 s), `lost` from at + 1.0 s, `ok` again at the
  instant the node is back; lost gyro/HMR3000/DVL -> horizontal setpoints zero, lost pressure ->
  vertical too; control resumes (non-zero setpoints) once the node is back;
- prop_dead / prop_stuck: THR_STATUS fault_bits -> that thruster `fault` in the very step the fault
  starts, `ok` in the step it ends; the true propeller stops / holds its speed meanwhile;
- stuck, delay: the frames keep coming but the vehicle flags them (hil/health.py: `stuck_samples`
  identical frames from a noisy sensor; a step stamp older than `max_delay_s`) -> `fault`, the same
  safe action as lost, exactly over the steps the docs state, `ok` and control again at the end;
- noise, bias: the node stays `ok` (no redundancy to detect them: documented), and the corrupted
  values demonstrably reach the controller (for stuck and delay too).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_bus_rig import ENV, ROOT, TRANSPORT, Pair, needs_bus, rig, rig_main, say_transport, snorkel  # noqa: E402

from hil.config import load_scenario  # noqa: E402
from hil.errors import ConfigError  # noqa: E402
from hil.faults import FaultSchedule, parse_fault  # noqa: E402

PERIOD = 0.1
STALE_S, LOST_S = 0.3, 1.0
EPS = 1e-6
HORIZONTAL_SENSORS = ("gyro", "hmr3000", "dvl")


# ------------------------------------------------------------------ rig (inside the namespace)
def rig_lockstep(params: dict, tmp: Path) -> dict:
    pair = Pair(
        params["scenario"],
        params.get("controller", "yaw=afsm"),
        "lockstep",
        tmp,
        world_args=params.get("world_args", []),
        vehicle_args=["--health-json", str(tmp / "health.json")],
    )
    try:
        rcs = pair.wait(params.get("timeout", 60))
        out = {
            "rc": rcs,
            "stderr": {s: pair.stderr(s) for s in pair.procs},
            "transport": pair.stats("vehicle").get("transport"),
        }
        if all(v == 0 for v in rcs.values()):
            out["health"] = json.loads((tmp / "health.json").read_text())
            with np.load(tmp / "world.npz") as z:
                out["truth"] = {k: z[k].tolist() for k in ("t", "omega0", "omega2", "yaw.v", "heave.x", "surge.v")}
        return out
    finally:
        pair.stop()


RIGS = {"lockstep": rig_lockstep}


def run_case(scenario: str, world_args=(), timeout=90) -> dict:
    r = rig(__file__, "lockstep", {"scenario": scenario, "world_args": list(world_args)}, timeout=timeout)
    assert r["rc"] == {"vehicle": 0, "world": 0}, r["stderr"]
    assert r["transport"] == TRANSPORT
    return r


_CACHE: dict[str, dict] = {}


def cached(scenario: str) -> dict:
    if scenario not in _CACHE:
        _CACHE[scenario] = run_case(scenario)
    return _CACHE[scenario]


# ------------------------------------------------------------------ expectations
# HMR3000 samples every 50 ms: its sample at at - 0.05 s travels with the frames of instant `at`, so
# the last frame the vehicle receives before the silence is at `at`; the 100 ms nodes' is at at - 0.1.
SUB_PERIOD_NODES = ("hmr3000",)


def last_rx(node: str, at: float) -> float:
    return at if node in SUB_PERIOD_NODES else at - PERIOD


def expected_silence_state(t: float, at: float, dur: float, node: str = "") -> str:
    """Node silent from `at` until `at + dur`; the vehicle judges age = now - last frame received."""
    if not (at - EPS <= t < at + dur - EPS):
        return "ok"
    age = t - last_rx(node, at)
    if age > LOST_S + EPS:
        return "lost"
    if age > STALE_S + EPS:
        return "stale"
    return "ok"


def steps(health, t0, t1):
    return [h for h in health if t0 - EPS <= h["t"] < t1 - EPS]


# ------------------------------------------------------------------ pure tests (no bus)
def test_fault_spec_parsing_and_validation():
    f = parse_fault("5:gyro:silence::2")
    assert (f.at_s, f.node, f.kind, f.value, f.duration_s) == (5.0, "gyro", "silence", 0.0, 2.0)
    assert parse_fault("10:pressure:bias:0.5:3").value == 0.5
    assert parse_fault("1.5:thruster_port:prop_dead").duration_s is None
    for bad, why in [
        ("1:gyro:prop_dead", "thruster"),
        ("1:gyro:melt", "unknown fault kind"),
        ("1:sonar:silence", "sonar"),
        ("x:gyro:silence", "numbers"),
        ("-1:gyro:silence", "0"),
        ("1:gyro:noise", "value > 0"),
        ("1:gyro", "AT:NODE:KIND"),
    ]:
        with pytest.raises(ConfigError, match=why):
            parse_fault(bad)


def test_schedule_orders_starts_and_ends():
    sc = load_scenario("fault-silence")
    s = FaultSchedule(sc.faults)
    assert [(a.t_s, a.node, a.start) for a in s.due(4.0)] == [(4.0, "gyro", True)]
    assert s.due(5.9) == []
    assert [(a.t_s, a.start) for a in s.due(6.0)] == [(6.0, False)]
    # back-to-back faults of one kind on one node: the end is applied before the next start
    s2 = FaultSchedule([parse_fault("1:gyro:silence::1"), parse_fault("2:gyro:silence::1")])
    assert [(a.t_s, a.start) for a in s2.due(2.0)] == [(1.0, True), (2.0, False), (2.0, True)]


def test_bad_fault_option_is_refused_before_the_bus_opens():
    p = subprocess.run(
        snorkel() + ["world", "fault-thruster", "--fault", "3:gyro:prop_stuck"],
        capture_output=True,
        text=True,
        env=ENV,
        cwd=ROOT,
        timeout=60,
    )
    assert p.returncode == 2 and "for thruster nodes" in p.stderr, p.stderr


def test_inproc_world_applies_schedule_at_control_instants():
    """In-process, the world's nodes carry the fault exactly over [at, at + duration)."""
    from hil.runner import Bench, run_inproc

    seen = []
    run_inproc(
        Bench.load("fault-thruster", "yaw=afsm"),
        on_step=lambda k, w, cs: seen.append((round(w.t_s, 6), w.nodes["thruster_port"].faults.prop_dead)),
    )
    on = [t for t, dead in seen if dead]
    assert on[0] == 4.0 and on[-1] == pytest.approx(6.9) and len(on) == 30


# ------------------------------------------------------------------ over the bus
SILENCE = [(f.node, f.at_s, f.duration_s) for f in load_scenario("fault-silence").faults]


@pytest.mark.hil
@needs_bus
@pytest.mark.parametrize("node,at,dur", SILENCE, ids=[f"{TRANSPORT}-{n}-{a:g}s" for n, a, _ in SILENCE])
def test_silence_detected_and_recovered(node, at, dur, record_property):
    say_transport(record_property, f"silence {node} at {at} s for {dur} s")
    h = cached("fault-silence")["health"]
    window = steps(h, at - 1.0, at + dur + 1.0)
    got = [(x["t"], x["states"][node]) for x in window]
    want = [(x["t"], expected_silence_state(x["t"], at, dur, node)) for x in window]
    assert got == want
    # other nodes unaffected
    for x in window:
        assert all(s == "ok" for n, s in x["states"].items() if n != node), x
    states = [s for _, s in got]
    if dur > STALE_S + PERIOD:
        first_stale = next(t for t, s in got if s == "stale")
        assert first_stale - last_rx(node, at) == pytest.approx(STALE_S + PERIOD, abs=EPS), (
            "stale at the first step more than 3 periods after the last frame"
        )
        record_property("detected_stale_after_s", first_stale - at)
    if dur > LOST_S + PERIOD:
        first_lost = next(t for t, s in got if s == "lost")
        assert first_lost - last_rx(node, at) == pytest.approx(LOST_S + PERIOD, abs=EPS), (
            "lost at the first step more than 1 s after the last frame"
        )
        record_property("detected_lost_after_s", first_lost - at)
    assert states[-1] == "ok"
    for x in window:
        lost = x["states"][node] == "lost"
        assert x["horizontal"] == ("zero" if lost and node in HORIZONTAL_SENSORS else "control"), x
        assert x["vertical"] == ("zero" if lost and node == "pressure" else "control"), x
        if x["horizontal"] == "zero":
            assert x["setpoints_N"][:2] == [0.0, 0.0] and "lost: " + node in x["reason"]
        if x["vertical"] == "zero":
            assert x["setpoints_N"][2:] == [0.0, 0.0]
    # control resumes: the horizontal thrusters are driven again once the node is back
    after = steps(h, at + dur, at + dur + 1.0)
    assert all(x["horizontal"] == "control" and x["vertical"] == "control" for x in after)
    assert any(abs(x["setpoints_N"][0]) > 0.01 for x in after)
    if node == "pressure":
        assert any(abs(x["setpoints_N"][2]) > 0.0 for x in after)


@pytest.mark.hil
@needs_bus
def test_silence_from_the_command_line(record_property):
    """`snorkel-hil world --fault AT:NODE:KIND::DURATION` works like a scenario [[faults]] entry."""
    say_transport(record_property, "--fault 2:dvl:silence::1.5 and 5:thruster_stbd:silence::0.5")
    r = run_case("fault-thruster", ["--fault", "2:dvl:silence::1.5", "--fault", "5:thruster_stbd:silence::0.5"])
    h = r["health"]
    for node, at, dur in (("dvl", 2.0, 1.5), ("thruster_stbd", 5.0, 0.5)):
        win = steps(h, at - 0.5, at + dur + 0.5)
        assert [x["states"][node] for x in win] == [expected_silence_state(x["t"], at, dur, node) for x in win]
    assert [x["horizontal"] for x in steps(h, 3.0, 3.5)] == ["zero"] * 5
    assert all(x["horizontal"] == "control" for x in steps(h, 3.5, 4.0))


@pytest.mark.hil
@needs_bus
@pytest.mark.parametrize(
    "node,kind,index,at,dur",
    [("thruster_port", "prop_dead", 0, 4.0, 3.0), ("thruster_vfwd", "prop_stuck", 2, 10.0, 3.0)],
    ids=[f"{TRANSPORT}-prop_dead", f"{TRANSPORT}-prop_stuck"],
)
def test_thruster_fault_bits(node, kind, index, at, dur, record_property):
    say_transport(record_property, f"{kind} {node}")
    r = cached("fault-thruster")
    h, tr = r["health"], r["truth"]
    win = steps(h, at - 1.0, at + dur + 1.0)
    assert [x["states"][node] for x in win] == ["fault" if at - EPS <= x["t"] < at + dur - EPS else "ok" for x in win]
    assert all(x["horizontal"] == "control" and x["vertical"] == "control" for x in win), (
        "thruster faults are reported, the others keep controlling (docs/can.md)"
    )
    t = np.array(tr["t"])
    om = np.array(tr[f"omega{index}"])
    during = (t >= at + 0.5) & (t < at + dur)
    if kind == "prop_dead":
        assert np.max(np.abs(om[during])) < 0.05 * max(1.0, np.max(np.abs(om)))
    else:
        i0 = int(np.argmin(np.abs(t - at)))
        assert np.allclose(om[(t >= at + 0.2) & (t < at + dur)], om[i0 + 1], atol=1e-6 + 0.02 * abs(om[i0 + 1]))
    # control resumes: after the fault the propeller follows its setpoint again
    after = (t > at + dur + 0.5) & (t < at + dur + 1.0)
    assert np.max(np.abs(np.diff(om[(t > at + dur) & (t < at + dur + 1.0)]))) > 0 or not after.any()


def detected_from(kind: str, at: float, value: float) -> float:
    """First step at which the vehicle flags a stuck/delayed gyro (docs/can.md): stuck -> the
    STUCK_SAMPLES-th identical frame (the last good one at at - 0.1 s is the first); delay -> the step
    at which the first delayed frame arrives (at + value)."""
    from hil.health import HealthConfig

    return at + (HealthConfig().stuck_samples - 2) * PERIOD if kind == "stuck" else at + value


@pytest.mark.hil
@needs_bus
@pytest.mark.parametrize("kind", ["stuck", "delay"], ids=lambda k: f"{TRANSPORT}-{k}")
def test_stuck_and_delayed_data_detected(kind, record_property):
    say_transport(record_property, kind)
    spec = next(f for f in load_scenario("fault-signals").faults if f.kind == kind)
    h = cached("fault-signals")["health"]
    at, dur = spec.at_s, spec.duration_s
    t_on = detected_from(kind, at, spec.value)
    win = steps(h, at - 1.0, at + dur + 1.0)
    got = [(x["t"], x["states"]["gyro"]) for x in win]
    assert got == [(x["t"], "fault" if t_on - EPS <= x["t"] < at + dur - EPS else "ok") for x in win]
    record_property("detected_after_s", t_on - at)
    for x in win:
        assert all(s == "ok" for n, s in x["states"].items() if n != "gyro"), x
        bad = x["states"]["gyro"] == "fault"
        assert x["horizontal"] == ("zero" if bad else "control") and x["vertical"] == "control", x
        if bad:
            assert x["setpoints_N"][:2] == [0.0, 0.0]
            assert ("fault: gyro (stuck: " if kind == "stuck" else "fault: gyro (delayed 0.50 s)") in x["reason"], x
    after = steps(h, at + dur, at + dur + 1.0)
    assert any(abs(x["setpoints_N"][0]) > 0.01 for x in after), "control resumes"


@pytest.mark.hil
@needs_bus
@pytest.mark.parametrize("kind", ["stuck", "noise", "bias", "delay"], ids=lambda k: f"{TRANSPORT}-{k}")
def test_content_faults_reach_the_vehicle(kind, record_property):
    say_transport(record_property, kind)
    r = cached("fault-signals")
    spec = next(f for f in load_scenario("fault-signals").faults if f.kind == kind)
    h, tr = r["health"], r["truth"]
    at, dur = spec.at_s, spec.duration_s
    win = steps(h, at - 1.0, at + dur + 1.0)
    if kind in ("noise", "bias"):
        assert all(all(s == "ok" for s in x["states"].values()) and x["horizontal"] == "control" for x in win), (
            "frames and heartbeats keep coming, values plausible: the vehicle cannot tell"
        )
    t = np.array([x["t"] for x in h])
    tt = np.array(tr["t"])
    assert np.allclose(t, tt[: len(t)])
    during = (t >= at + 0.6) & (t < at + dur)
    before = (t >= at - 3.0) & (t < at)
    if kind == "stuck":  # gyro: the yaw rate the controller sees is frozen while the truth moves
        meas = np.array([x["vel"]["yaw"] for x in h])
        assert np.ptp(meas[(t >= at) & (t < at + dur)]) == 0.0
        # (the truth moves less than before detection existed: horizontal thrust is zero from at + 0.6 s)
        assert np.ptp(np.array(tr["yaw.v"])[: len(t)][(t >= at) & (t < at + dur)]) > math.radians(1)
        assert np.ptp(meas[(t >= at + dur) & (t < at + dur + 1.0)]) > 0
    elif kind == "noise":  # DVL: surge velocity error std ~ the injected 0.05 m/s
        err = np.array([x["vel"]["surge"] for x in h]) - np.array(tr["surge.v"])[: len(t)]
        assert 0.03 < np.std(err[during]) < 0.08 and np.std(err[before]) < 0.01
    elif kind == "bias":  # pressure: measured depth - true depth ~ +0.5 m (5 cm quantisation)
        err = np.array([x["pos"]["heave"] for x in h]) - np.array(tr["heave.x"])[: len(t)]
        assert abs(np.mean(err[(t >= at) & (t < at + dur)]) - spec.value) < 0.06
        assert abs(np.mean(err[before])) < 0.06
        assert abs(np.mean(err[(t >= at + dur + 0.2) & (t < at + dur + 1.0)])) < 0.1
    else:  # delay: the gyro rate the controller sees lags the truth by 5 periods
        meas = np.array([x["vel"]["yaw"] for x in h])
        true = np.array(tr["yaw.v"])[: len(t)]
        idx = np.nonzero(during)[0]
        lag = min(range(0, 12), key=lambda L: float(np.mean(np.abs(meas[idx] - true[idx - L]))))
        record_property("delay_lag_steps", lag)
        assert lag == round(spec.value / PERIOD) + 1 or lag == round(spec.value / PERIOD), lag
        idx2 = np.nonzero((t >= at + dur + 0.2) & (t < at + dur + 2.0))[0]
        lag2 = min(range(0, 12), key=lambda L: float(np.mean(np.abs(meas[idx2] - true[idx2 - L]))))
        assert lag2 <= 1, "no lag once the node is back"


if __name__ == "__main__":
    rig_main(RIGS)
