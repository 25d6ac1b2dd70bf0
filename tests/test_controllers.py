"""Controllers: eq. 16 reproduces Table 6; a switch between laws is bumpless."""

from __future__ import annotations

import numpy as np
import pytest

from hil.config import DOFS, load_controllers, load_vehicle
from hil.controllers import make
from hil.controllers.base import DofSample
from hil.controllers.context import ControllerContext
from hil.nominal import nominal_dof, pi_gains_from_sliding
from hil.runner import SETPOINT_MESSAGES, Bench
from hil.vehicle_inputs import VehicleInputs

CFG = load_controllers()
NOM = load_vehicle().nominal
CTX = ControllerContext(CFG, NOM, 0.1919)


@pytest.mark.parametrize("dof", DOFS)
def test_eq_16_reproduces_table_6_pi_gains_within_1_percent(dof):
    sg = CFG.sliding[dof]
    kp, ki = pi_gains_from_sliding(sg.lam, sg.eta, sg.B, nominal_dof(NOM, dof).g)
    np.testing.assert_allclose(kp, CFG.pi[dof].Kp, rtol=0.01)
    np.testing.assert_allclose(ki, CFG.pi[dof].Ki, rtol=0.01)


def test_pi_law_is_eq_4_with_e_equal_x_minus_x_d():
    c = make("pi", "yaw", ctx=CTX)
    out = c.update(DofSample(e=0.2, de=-0.1, a_d=0.0, xi=(0, 0, 0, 0), tau_max_si=10.0, dt_s=0.1))
    np.testing.assert_allclose(out.tau, -(CFG.pi["yaw"].Kp * -0.1 + CFG.pi["yaw"].Ki * 0.2), rtol=1e-15)


def test_unknown_controller_name_is_refused():
    with pytest.raises(ValueError, match="unknown controller"):
        make("lqr", "yaw", ctx=CTX)


def _run_with_switches(switches: dict[int, str], scenario="paper-5.1-square", first="pi", n_steps=1400):
    """run_inproc's loop, with pilot.select(yaw, name) at the given control steps."""
    bench = Bench.load(scenario, f"yaw={first}", seed=1)
    codec = __import__("drivers.can_codec", fromlist=["CanCodec"]).CanCodec()
    world = bench.make_world(codec)
    inputs = VehicleInputs()
    fid = {m: codec.frame_id(m) for m in codec.message_names()}

    def deliver(frames, t_s):
        for name, sig in frames:
            n, s = codec.decode(fid[name], codec.encode(name, sig))
            inputs.ingest(n, s, t_s)

    deliver(world.start(), 0.0)
    pilot = bench.make_autopilot(inputs)
    period = bench.ctrl.control_period_s
    taus, offsets, active = [], {}, []
    for k in range(n_steps):
        if k in switches:
            pilot.select("yaw", switches[k])
        cs = pilot.step(k * period, inputs.sensors)
        taus.append(cs.tau_si["yaw"])
        active.append(pilot.channels["yaw"].active)
        if k in switches:
            offsets[k] = pilot.channels["yaw"].bump_offset_si
        applied = {}
        for i, (msg, thrust) in enumerate(zip(SETPOINT_MESSAGES, cs.setpoints_N)):
            _, sig = codec.decode(fid[msg], codec.encode(msg, {"thrust_setpoint_N": thrust, "step": k & 0xFFFF}))
            applied[i] = sig["thrust_setpoint_N"]
        world.apply_setpoints(applied, k * period)
        deliver(world.advance(), (k + 1) * period)
    return np.array(taus), offsets, active


@pytest.mark.slow
def test_switch_pi_afsm_sm_mid_run_shows_no_bump_in_the_yaw_demand():
    switches = {500: "afsm", 1100: "sm"}  # 50 s and 110 s: mid half-period of the square
    taus, offsets, active = _run_with_switches(switches)
    assert active[499] == "pi" and active[500] == "afsm" and active[1099] == "afsm" and active[1100] == "sm"
    d = np.abs(np.diff(taus))  # d[k-1] = |tau_k - tau_{k-1}|
    near = {k - 1 + j for k in switches for j in (0, 1)}
    normal = d[[i for i in range(400, d.size) if i not in near]]
    p50, p99 = np.percentile(normal, [50, 99])
    for k in switches:
        assert d[k - 1] <= p50, (k, d[k - 1], p50)  # the switch instant itself
        assert d[k] <= p99, (k, d[k], p99)  # and the first step of the decay
        # not vacuous: without the carried offset the demand would have jumped by |offset|
        assert abs(offsets[k]) > p50, (k, offsets[k], p50)
    assert np.all(np.isfinite(taus))


def test_switch_back_keeps_the_afsm_estimator():
    bench = Bench.load("paper-5.1-square", "yaw=afsm", seed=1)
    pilot = bench.make_autopilot(VehicleInputs())
    s = VehicleInputs().sensors
    s.depth_m = 1.0
    for k in range(30):
        s.yaw_rate_rad_s = 0.05 * (k % 7)
        pilot.step(k * 0.1, s)
    ch = pilot.channels["yaw"]
    theta = ch.controllers["afsm"].theta_f.copy()
    assert np.linalg.norm(theta) > 0.0
    pilot.select("yaw", "pi")
    pilot.step(3.0, s)
    assert ch.active == "pi"
    np.testing.assert_array_equal(ch.controllers["afsm"].theta_f, theta)  # untouched while away
    pilot.select("yaw", "afsm")
    pilot.step(3.1, s)
    assert ch.active == "afsm" and ch.controllers["afsm"] is not None
    assert not np.array_equal(ch.controllers["afsm"].theta_f, np.zeros_like(theta))


def _close(a, b, rel=1e-12, floor=1e-15) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return bool(np.all(np.abs(a - b) <= np.maximum(rel * np.abs(b), floor)))


@pytest.mark.parametrize("dof", DOFS)
def test_afsm_compiled_step_agrees_with_eq_7_then_the_plain_adaptation_steps_within_1e_12(dof):
    """AfsmController.step (the compiled kernel, hil/kernel/afsm_law.py) against law's eq. 7 and
    step_theta_f/g (numpy, the clear version) within 1e-12 relative, absolute floor 1e-15 (the
    kernel's dot products sum left to right, BLAS's in its own order), over a sequence that drives
    theta onto the spheres and theta_g onto eps."""
    from hil.adaptation import step_theta_f, step_theta_g
    from hil.controllers.base import sat

    ad, sg = CFG.adaptation[dof], CFG.sliding[dof]
    c = make("afsm", dof, ctx=CTX)
    tf, tg = c.theta_f.copy(), c.theta_g.copy()
    rng = np.random.default_rng(7)
    for k in range(1500):
        scale = (0.05, 1.0, 50.0)[k // 500]
        e, de, a_d = (float(v) for v in rng.normal(0.0, scale, 3))
        xi = tuple(float(v) for v in rng.normal(0.0, 0.5, 4))
        out = c.step(e, de, a_d, xi, 10.0, CFG.control_period_s)
        s = de + sg.lam * e
        zf, zg = c.basis_f.zeta(xi), c.basis_g.zeta(xi)
        f_hat, g_hat = float(tf.dot(zf)), float(tg.dot(zg))
        tau = (-f_hat + a_d - sg.lam * de - sg.eta * sat(sg.B * s)) / g_hat
        tf = step_theta_f(tf, s, zf, ad.r1, ad.M_f, CFG.control_period_s)
        tg = step_theta_g(tg, s, zg, tau, ad.r2, ad.M_g, ad.eps, CFG.control_period_s)
        assert _close([out.tau, out.s, out.f_hat, out.g_hat], [tau, s, f_hat, g_hat]), k
        assert _close([out.theta_f_norm, out.theta_g_norm], [np.sqrt(float(tf @ tf)), np.sqrt(float(tg @ tg))]), k
        assert _close(c.theta_f, tf) and _close(c.theta_g, tg), k
        tf, tg = c.theta_f.copy(), c.theta_g.copy()  # one step's agreement at a time, not drift
    assert np.sqrt(float(tf @ tf)) >= ad.M_f * (1 - 1e-9) and float(tg.min()) <= ad.eps * (1 + 1e-9)


def test_reference_shape_functions_equal_shape_value_for_every_shape():
    from hil.config import ReferenceSpec
    from hil.reference import shape_function, shape_value

    ts = [-1.0, 0.0, 1e-9] + list(np.random.default_rng(3).uniform(-5.0, 200.0, 3000))
    for shape in ("square", "triangle", "sine", "step", "ramp", "constant"):
        spec = ReferenceSpec(shape=shape, kind="position", amplitude=0.7, offset=-0.2, frequency_hz=0.013, start_s=2.5)
        fn = shape_function(spec)
        assert [fn(float(t)) for t in ts] == [shape_value(spec, float(t)) for t in ts], shape


@pytest.mark.parametrize("dof", DOFS)
def test_afsm_aw_compiled_step_agrees_with_its_clear_update_within_1e_12(dof):
    """AfsmAwController.step (hedge in Python, eq. 7 + limit + eq. 12a-c in the compiled kernel)
    against its update() (law() and adapt(), numpy) one step at a time, from the same state, over a
    sequence that saturates the demand (a small tau_max, and none at all) and drives theta to its bounds."""
    fast, clear = make("afsm-aw", dof, ctx=CTX), make("afsm-aw", dof, ctx=CTX)
    rng = np.random.default_rng(11)
    limited = 0
    for k in range(1500):
        scale = (0.05, 1.0, 50.0)[k // 500]
        e, de, a_d = (float(v) for v in rng.normal(0.0, scale, 3))
        xi = tuple(float(v) for v in rng.normal(0.0, 0.5, 4))
        tau_max_si = (0.0, 0.5, 10.0, 1e6)[k % 4]
        clear._state = fast._state.copy()
        clear.delta_x, clear.delta_v = fast.delta_x, fast.delta_v
        a = fast.step(e, de, a_d, xi, tau_max_si, CFG.control_period_s)
        b = clear.update(DofSample(e=e, de=de, a_d=a_d, xi=xi, tau_max_si=tau_max_si, dt_s=CFG.control_period_s))
        assert _close([a.tau, a.s, a.f_hat, a.g_hat], [b.tau, b.s, b.f_hat, b.g_hat]), k
        assert _close([a.theta_f_norm, a.theta_g_norm], [b.theta_f_norm, b.theta_g_norm]), k
        assert _close(
            [a.extra["hedge_position"], a.extra["hedge_velocity"]],
            [b.extra["hedge_position"], b.extra["hedge_velocity"]],
        ), k
        assert _close(fast.theta_f, clear.theta_f) and _close(fast.theta_g, clear.theta_g), k
        limited += tau_max_si > 0.0 and abs(b.tau) >= tau_max_si / fast.si_per_unit * (1 - 1e-12)
    assert limited > 200  # the limit was exercised (beside tau_max = 0), not only the free law
