"""The Rerun viewer `review` spawns has usage analytics off unless the user opts in
(station/viewer_privacy.py); checked with Rerun's own `rerun analytics config`."""

from __future__ import annotations

import json
import os
import subprocess

import pytest

from station import viewer_privacy
from station.viewer_privacy import analytics_disabled_env, viewer_environment


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "user-config"))  # the user's own config
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "user-data"))
    return tmp_path


def _rerun_config(env_overrides):
    env = {**os.environ, **env_overrides}
    r = subprocess.run(
        [viewer_privacy.rerun_executable(), "analytics", "config"], env=env, capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout[r.stdout.index("{") :])


def test_the_viewer_env_has_analytics_disabled_by_rerun_s_own_reading(cache):
    over = analytics_disabled_env()
    assert over["XDG_CONFIG_HOME"].startswith(str(cache / "cache"))
    cfg = _rerun_config(over)
    assert cfg["analytics_enabled"] is False
    assert cfg["config_file_path"].startswith(over["XDG_CONFIG_HOME"])
    # the user's own Rerun config is never written, and nothing was queued in the user's data folder
    assert not (cache / "user-config" / "rerun").exists()
    assert not (cache / "user-data" / "rerun").exists()


def test_viewer_environment_sets_the_private_config_only_while_spawning_and_drops_force(cache, monkeypatch):
    monkeypatch.setenv("FORCE_RERUN_ANALYTICS", "1")
    before = dict(os.environ)
    with viewer_environment(opt_in=False) as over:
        assert os.environ["XDG_CONFIG_HOME"] == over["XDG_CONFIG_HOME"] != before["XDG_CONFIG_HOME"]
        assert "FORCE_RERUN_ANALYTICS" not in os.environ
    assert dict(os.environ) == before


def test_opting_in_leaves_the_environment_as_is(cache):
    before = dict(os.environ)
    with viewer_environment(opt_in=True) as over:
        assert over == {} and dict(os.environ) == before
    assert not (cache / "cache").exists()


@pytest.mark.parametrize("opt_in", [False, True])
def test_review_spawns_the_viewer_inside_that_environment(cache, tmp_path, monkeypatch, opt_in):
    import rerun as rr
    from fixtures_log import write_synthetic_log

    from station.review import review

    log = tmp_path / "run.mcap"
    write_synthetic_log(log, duration_s=2.0)
    seen = {}

    class Spawned(Exception):
        pass

    def spawn(self, *a, **k):
        seen["XDG_CONFIG_HOME"] = os.environ.get("XDG_CONFIG_HOME")
        raise Spawned

    monkeypatch.setattr(rr.RecordingStream, "spawn", spawn)
    with pytest.raises(Spawned):
        review(log, spawn=True, analytics=opt_in)
    if opt_in:
        assert seen["XDG_CONFIG_HOME"] == str(cache / "user-config")
    else:
        assert _rerun_config({"XDG_CONFIG_HOME": seen["XDG_CONFIG_HOME"]})["analytics_enabled"] is False
