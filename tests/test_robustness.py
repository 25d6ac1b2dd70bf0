"""The paper findings hold on truth profiles the project has never seen, drawn inside the
declared box of the robustness-declared campaign (docs/robustness.md)."""

from __future__ import annotations

import pytest

from hil import paper
from hil.campaign.spec import Sample, load_campaign, sample_profiles
from hil.config import load_plant
from hil.robustness import profile_values, write_profile

SAMPLER_SEED = 20260213  # fixed: the same three profiles every run; not the seed of any study run
DECLARED = load_campaign("robustness-declared").spec.sample
PROFILES = [
    p
    for p, _ in sample_profiles(
        Sample(n=3, seed=SAMPLER_SEED, base=DECLARED.base, range=DECLARED.range), "test-robustness"
    )
]


def test_profiles_inside_declared_range_and_not_tank():
    tank = profile_values(load_plant("tank"))
    for p in PROFILES:
        v = profile_values(p)
        assert v != tank
        for k, (lo, hi) in DECLARED.range.items():
            assert lo <= v[k] <= hi, (p.name, k, v[k])


def test_profile_round_trips_through_toml(tmp_path):
    p = PROFILES[0]
    assert load_plant(str(write_profile(p, tmp_path))) == p


def test_candidate_campaign_draws_the_profiles_tabulated_before_the_engine():
    """Profile robust-s0-0 of the earlier study (hil.robustness before campaigns, sampler seed 0)."""
    c = load_campaign("robustness-candidate")
    first = dict(c.cases[0].deviations)
    assert first == pytest.approx(
        {
            "added_mass_scale": 1.39,
            "drag_scale": 1.69,
            "thrust_coefficient_scale": 0.87,
            "advance_speed_loss": 0.13,
            "tether_drag_N_per_m_s": 2.6,
            "net_buoyancy_N": -1.9,
        },
        abs=0.051,
    )  # the table rounds to 0.01 and 0.1


@pytest.mark.slow
@pytest.mark.parametrize("profile", PROFILES, ids=[p.name for p in PROFILES])
def test_findings_hold_on_unseen_profile(profile, tmp_path):
    path = write_profile(profile, tmp_path)
    results = paper.findings(paper.run_all(plant=str(path), workers=0))  # one process: see test_closed_loop
    failed = [
        (f["experiment"], f["claim"], f["values"]) for f in results if not f.get("reported_only") and not f["holds"]
    ]
    assert not failed, f"{profile_values(profile)}: {failed}"
