"""The paper findings hold on truth profiles the project has never seen, drawn inside the
declared range (hil.robustness.DECLARED_RANGE, docs/paper-readings.md, docs/robustness.md)."""
from __future__ import annotations

import pytest

from hil import paper
from hil.config import load_plant
from hil.robustness import DECLARED_RANGE, KEYS, profile_values, sample_profiles, write_profile

SAMPLER_SEED = 20260213   # fixed: the same three profiles every run; not the seed of any study run
PROFILES = sample_profiles(DECLARED_RANGE, 3, SAMPLER_SEED)


def test_profiles_inside_declared_range_and_not_tank():
    tank = profile_values(load_plant("tank"))
    for p in PROFILES:
        v = profile_values(p)
        assert v != tank
        for k in KEYS:
            lo, hi = DECLARED_RANGE[k]
            assert lo <= v[k] <= hi, (p.name, k, v[k])


def test_profile_round_trips_through_toml(tmp_path):
    p = PROFILES[0]
    assert load_plant(str(write_profile(p, tmp_path))) == p


@pytest.mark.slow
@pytest.mark.parametrize("profile", PROFILES, ids=[p.name for p in PROFILES])
def test_findings_hold_on_unseen_profile(profile, tmp_path):
    path = write_profile(profile, tmp_path)
    results = paper.findings(paper.run_all(plant=str(path)))
    failed = [(f["experiment"], f["claim"], f["values"]) for f in results
              if not f.get("reported_only") and not f["holds"]]
    assert not failed, f"{profile_values(profile)}: {failed}"
