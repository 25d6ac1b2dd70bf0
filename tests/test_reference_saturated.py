"""Section 5.3's remedy as a reference option, the 5.1 measure and the findings' spread (issue 15)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil import paper
from hil.config import load_controllers, load_scenario, load_vehicle, parse_reference
from hil.metrics import dof_metrics
from hil.nominal import nominal_dof
from hil.reference import ReferenceGenerator

HEAVE_CAPACITY_N = 2 * 17.55  # two vertical thrusters at the configs' limit


def _gen(limit: str, amplitude_m: float = 0.3):
    spec = parse_reference(
        "heave",
        {
            "shape": "square",
            "amplitude_m": amplitude_m,
            "offset_m": 0.7,
            "frequency_hz": 0.025,
            "velocity_limit": limit,
        },
    )
    nominal = nominal_dof(load_vehicle().nominal, "heave")
    T = load_controllers().reference_model["heave_time_constant_s"]
    return ReferenceGenerator(spec, T, 0.1, 1.0, nominal), nominal


def test_saturated_reference_limits_derive_from_thrust_mass_and_drag_only():
    gen, n = _gen("propulsion")
    v_max, a_max = gen.saturation_limits(HEAVE_CAPACITY_N)
    assert v_max == pytest.approx(math.sqrt(HEAVE_CAPACITY_N / 215.25), rel=1e-12)  # Table 3 heave drag
    assert a_max == pytest.approx(HEAVE_CAPACITY_N / 226.0, rel=1e-12)  # Table 3 heave mass
    assert n.drag == 215.25 and n.mass == 226.0


def test_saturated_reference_never_exceeds_its_speed_and_acceleration_and_reaches_the_step():
    gen, _ = _gen("propulsion", amplitude_m=2.0)  # a 4 m square: the speed limit binds
    v_max, a_max = gen.saturation_limits(HEAVE_CAPACITY_N)
    pts = [gen.step(0.1 * k, HEAVE_CAPACITY_N) for k in range(400)]  # the first 40 s: 2.7 -> -1.3 m at 20 s
    v = np.array([p.v_d for p in pts])
    a = np.array([p.a_d for p in pts])
    x = np.array([p.x_d for p in pts])
    assert np.max(np.abs(v)) <= v_max * (1 + 1e-12)
    assert np.max(np.abs(v)) >= 0.99 * v_max  # and it does use it
    assert np.max(np.abs(a)) <= a_max * (1 + 1e-9)
    assert x[199] == pytest.approx(2.7, abs=0.01)  # reached the first level before the edge at 20 s
    assert np.all(np.diff(x[:200]) >= -1e-12)  # no overshoot-and-return on the way up
    # Euler integral of v_d
    np.testing.assert_allclose(np.diff(x), 0.1 * v[1:], rtol=0, atol=1e-12)


def test_table5_reference_ignores_the_capacity_and_has_its_unbounded_first_step_acceleration():
    gen, _ = _gen("none")
    ref_a = [gen.step(0.1 * k, HEAVE_CAPACITY_N) for k in range(250)]
    gen_b, _ = _gen("none")
    ref_b = [gen_b.step(0.1 * k) for k in range(250)]
    assert [p.x_d for p in ref_a] == [p.x_d for p in ref_b]
    # at the 20 s edge the filtered square's a_d is 0.6 m / 3.33 s / 0.1 s: ten times a_max
    assert max(abs(p.a_d) for p in ref_a) > 10 * HEAVE_CAPACITY_N / 226.0


def test_velocity_limit_is_rejected_on_a_velocity_reference_and_on_an_unknown_value():
    with pytest.raises(ValueError, match="velocity_limit applies to position references"):
        parse_reference("yaw", {"shape": "square", "amplitude_deg_s": 10.0, "velocity_limit": "propulsion"})
    with pytest.raises(ValueError, match="velocity_limit must be 'none' or 'propulsion', got 'fast'"):
        parse_reference("heave", {"shape": "square", "amplitude_m": 0.3, "velocity_limit": "fast"})


def test_saturated_scenarios_load_with_the_option_and_nothing_else_changed():
    for base in ("paper-5.3-square", "paper-5.2-square", "paper-5.2-triangle", "bench-5.2-triangle-fast"):
        a, b = load_scenario(base), load_scenario(base + "-saturated")
        dof = a.test_dof
        assert a.reference_for(dof).velocity_limit == "none" and b.reference_for(dof).velocity_limit == "propulsion"
        assert a.reference_for(dof).model_copy(update={"velocity_limit": "propulsion"}) == b.reference_for(dof)
        assert a.conditions == b.conditions and a.duration_s == b.duration_s


def test_position_error_measured_is_the_error_against_the_vehicles_own_position():
    t = np.arange(0, 10, 0.1)
    x_d = np.sin(t)
    x_true = x_d + 0.3  # a drift only the truth has
    x_meas = x_d + 0.01 * np.cos(t)
    m = dof_metrics(t, x_d, np.cos(t), x_true, np.cos(t), np.zeros((t.size, 4)), 17.55, "yaw", 2.0, x_meas=x_meas)
    assert m["position_error"] == pytest.approx(0.3, abs=1e-12)
    sel = t >= 2.0 - 1e-9
    assert m["position_error_measured"] == pytest.approx(np.mean(np.abs(0.01 * np.cos(t[sel]))), rel=1e-12)
    assert "position_error_measured" not in dof_metrics(
        t, x_d, x_d, x_true, x_d, np.zeros((t.size, 4)), 17.55, "yaw", 2.0
    )


def _exps(measured: dict, truth: dict) -> list[dict]:
    """Experiments whose yaw errors are given per controller (both 5.1), the rest all 1.0."""
    out = []
    for e in paper.EXPERIMENTS:
        ctrls = {}
        for c in paper.CONTROLLERS:
            d = {"position_error": 1.0, "velocity_error": 1.0, "position_error_measured": 1.0}
            if e.startswith("paper-5.1"):
                d = {"position_error": truth[c], "velocity_error": 1.0, "position_error_measured": measured[c]}
            ctrls[c] = {"dofs": {"yaw": d, "heave": dict(d), "surge": dict(d)}}
        out.append({"id": e, "controllers": ctrls})
    return out


def test_5_1_position_finding_is_decided_on_the_measured_error_with_the_truth_ratio_beside_it():
    exps = _exps(
        {"pi": 0.07, "sm": 0.03, "afsm": 0.006, "afsm-aw": 0.006},
        {"pi": 0.10, "sm": 0.06, "afsm": 0.062, "afsm-aw": 0.062},
    )
    f = [x for x in paper.findings(exps) if x["experiment"] == "paper-5.1-triangle" and "position" in x["claim"]][0]
    assert f["measure"] == "yaw.position_error_measured"
    assert f["holds"] and f["ratio"] == pytest.approx(0.2)
    assert f["truth_ratio"] == pytest.approx(0.062 / 0.06)  # the truth would have failed it


def _rows(seed: int, afsm_measured: float) -> list[dict]:
    rows = []
    for e in paper.EXPERIMENTS:
        for c in paper.CONTROLLERS:
            r = {
                "scenario": e,
                "controller": c,
                "plant": "tank",
                "seed": seed,
                "run_seed": seed,
                "error": None,
                "transport": "inproc",
            }
            for dof in ("surge", "heave", "yaw"):
                r[f"{dof}.position_error"] = 1.0 if c != "afsm" else 0.5
                r[f"{dof}.velocity_error"] = 1.0
                r[f"{dof}.position_error_measured"] = afsm_measured if c == "afsm" else 1.0
            rows.append(r)
    return rows


def test_seed_spread_holds_only_when_every_seed_holds_and_names_the_failing_seeds():
    rows = _rows(1, 0.5) + _rows(2, 1.2) + _rows(3, 0.8)
    sp = paper.seed_spread(rows)
    f = [s for s in sp if s["experiment"] == "paper-5.1-square" and "position" in s["claim"]][0]
    assert (f["ratio_min"], f["ratio_median"], f["ratio_max"]) == pytest.approx((0.5, 0.8, 1.2))
    assert not f["holds_all"] and f["failing_seeds"] == [2] and f["groups"] == 3
    assert f["truth_ratio_max"] == pytest.approx(0.5) and f["truth_failing_seeds"] == []
    v = [s for s in sp if s["experiment"] == "paper-5.1-square" and "velocity" in s["claim"]][0]
    assert v["holds_all"] and v["failing_seeds"] == []


def test_paper_prints_measure_spread_and_verdict_for_a_finding():
    from hil.commands.paper import finding_line

    rows = _rows(1, 0.5) + _rows(2, 1.2)
    sp = paper.seed_spread(rows)
    one = paper.findings(paper.experiments_from_rows(_rows(1, 0.5)))
    i = [k for k, s in enumerate(sp) if s["experiment"] == "paper-5.1-square" and "position" in s["claim"]][0]
    line = finding_line(one[i], sp[i])
    assert line.startswith("[DOES NOT HOLD]") and "measure yaw.position_error_measured" in line
    assert "min 0.500  median 0.850  max 1.200" in line and "holds on 1 of 2, not on seeds 2" in line
    assert "against the true state" in line


def test_readings_replace_only_their_block_and_name_a_missing_one():
    from hil.readings import replace_block

    doc = "prose\n<!-- hil.readings:t -->\nold\n<!-- /hil.readings:t -->\nmore prose\n"
    new = replace_block(doc, "t", "| a |\n")
    assert new == "prose\n<!-- hil.readings:t -->\n| a |\n<!-- /hil.readings:t -->\nmore prose\n"
    assert replace_block(new, "t", "x") == "prose\n<!-- hil.readings:t -->\nx\n<!-- /hil.readings:t -->\nmore prose\n"
    with pytest.raises(ValueError, match="no block '<!-- hil.readings:u -->'"):
        replace_block(doc, "u", "x")


def test_spread_table_gives_a_verdict_per_finding_from_every_seed():
    from hil.readings import spread_table

    md = spread_table(_rows(1, 0.5) + _rows(2, 1.2))
    line = [ln for ln in md.splitlines() if ln.startswith("| paper-5.1-square | afsm yaw.position_error")][0]
    assert "| 0.500 | 0.850 | 1.200 | 1 of 2 (not: 2) | **does not hold** |" in line
