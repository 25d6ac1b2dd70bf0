"""Campaign files: the shipped ones load, bad ones are refused naming file, key and range, and
sampled profiles are reproducible and inside their ranges."""

from __future__ import annotations

import pytest

from hil.campaign.spec import SAMPLE_KEYS, load_campaign
from hil.config import ConfigError, load_plant
from hil.robustness import profile_values

SHIPPED = ("paper-seeds", "robustness-declared", "robustness-candidate", "ci-smoke")


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_campaigns_load_with_unique_cases(name):
    c = load_campaign(name)
    ids = [x.case_id for x in c.cases]
    assert len(ids) == len(set(ids)) > 0


def test_paper_seeds_is_five_experiments_four_controllers_twenty_seeds_on_tank():
    c = load_campaign("paper-seeds")
    assert len(c.cases) == 5 * 4 * 20
    assert {x.plant for x in c.cases} == {"tank"}
    assert sorted({x.seed for x in c.cases}) == list(range(1, 21))


def test_ci_smoke_is_lockstep():
    assert {x.transport for x in load_campaign("ci-smoke").cases} == {"lockstep"}


def test_sampler_is_reproducible_and_per_dof_ranges_draw_each_dof(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(
        'name = "s"\nscenarios = ["paper-5.1-square"]\ncontrollers = ["pi"]\n[sample]\nn = 4\nseed = 9\n'
        "[sample.range]\ndrag_scale = { yaw = [1.5, 2.0], surge = [0.5, 0.6] }\nnet_buoyancy_N = [-1, 1]\n"
    )
    a, b = load_campaign(str(p)), load_campaign(str(p))
    assert [x.deviations for x in a.cases] == [x.deviations for x in b.cases]
    assert len({x.plant for x in a.cases}) == 4
    for x in a.cases:
        d = dict(x.deviations)
        assert set(d) == {"drag_scale.surge", "drag_scale.yaw", "net_buoyancy_N"}
        assert 1.5 <= d["drag_scale.yaw"] <= 2.0 and 0.5 <= d["drag_scale.surge"] <= 0.6
        assert x.profile["drag_scale"]["heave"] == 1.0  # not sampled: the base (nominal)


def test_declared_profiles_inside_the_declared_box_and_not_tank():
    c = load_campaign("robustness-declared")
    box = c.spec.sample.range
    tank = profile_values(load_plant("tank"))
    for case in c.cases:
        dev = dict(case.deviations)
        assert set(dev) == set(SAMPLE_KEYS)
        assert dev != tank
        for k, v in dev.items():
            assert box[k][0] <= v <= box[k][1], (case.plant, k, v)


def _write(tmp_path, body: str):
    p = tmp_path / "bad.toml"
    p.write_text('name = "bad"\nscenarios = ["paper-5.1-square"]\ncontrollers = ["pi"]\n' + body)
    return p


@pytest.mark.parametrize(
    "body, names",
    [
        ("seeds = { from = 1, count = 0 }\n", ["seeds", "count", "greater than or equal to 1"]),
        ('transport = "carrier-pigeon"\n', ["transport", "inproc", "lockstep"]),
        ('[[check]]\nmetric = "yaw.wobble"\nmax = 1.0\n', ["check.metric", "position_error", "yaw.wobble"]),
        ('[[check]]\nmetric = "yaw.effort"\n', ["check", "max or min"]),
        ("[sample]\nn = 3\n[sample.range]\ndrag_scale = [2.0, 1.0]\n", ["sample.range.drag_scale", "low <= high"]),
        ("[sample]\nn = 3\n[sample.range]\nwobble = [0.0, 1.0]\n", ["sample.range.wobble", "thrust_coefficient_scale"]),
        ("[sample]\nn = 3\n[sample.range]\ndrag_scale = { pitch = [1.0, 2.0] }\n", ["drag_scale", "pitch", "yaw"]),
        ("[sample]\nn = 3\n[sample.range]\ndrag_scale = [1.0, 20.0]\n", ["drag_scale", "less than or equal to 10"]),
        ("timeout_s = -1\n", ["timeout_s", "greater than 0"]),
        ("wobble = 1\n", ["wobble", "Extra inputs"]),
    ],
)
def test_bad_campaign_file_names_file_key_and_range(tmp_path, body, names):
    p = _write(tmp_path, body)
    with pytest.raises(ConfigError) as err:
        load_campaign(str(p))
    msg = str(err.value)
    assert str(p) in msg
    for n in names:
        assert n in msg, msg


def test_unknown_scenario_and_controller_are_named(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text('name = "c"\nscenarios = ["no-such-scenario"]\ncontrollers = ["pi"]\n')
    with pytest.raises(ConfigError, match=r"c\.toml.*no scenario named 'no-such-scenario'"):
        load_campaign(str(p))
    p.write_text('name = "c"\nscenarios = ["paper-5.1-square"]\ncontrollers = ["pid"]\n')
    with pytest.raises(ConfigError, match=r"c\.toml.*unknown controller 'pid'"):
        load_campaign(str(p))


def test_a_case_listed_twice_is_refused(tmp_path):
    p = _write(tmp_path, "seeds = [1, 1]\n")
    with pytest.raises(ConfigError, match="appears twice"):
        load_campaign(str(p))
