"""The Rerun viewer that `review` starts sends no usage analytics unless the user opts in.

Rerun's viewer (rerun-sdk 0.46) reports usage events to Rerun's servers unless its analytics
config, ``$XDG_CONFIG_HOME/rerun/analytics.json`` (``~/.config/rerun``), says
``"analytics_enabled": false``; that file is what ``rerun analytics disable`` writes, and the
viewer reads nothing else for the opt-out (``FORCE_RERUN_ANALYTICS`` only turns it *on*).

So that we never touch the user's own Rerun config, the viewer is spawned with
``XDG_CONFIG_HOME`` pointing at a folder of ours (``private_config_home``) in which
``rerun analytics disable`` has been run once, with the data folder of that call private too,
so not even its own queued event lands where an opted-in viewer would send it.  The viewer keeps
its UI state, which lives under ``XDG_DATA_HOME``, untouched.  ``review --rerun-analytics``
(opt in) spawns it with the user's environment as is.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

from drivers.errors import LogError


def private_config_home(env: Mapping[str, str] | None = None) -> Path:
    """Our XDG config home for the viewer: ``$XDG_CACHE_HOME/snorkel-hil/rerun-config``."""
    env = os.environ if env is None else env
    cache = Path(env.get("XDG_CACHE_HOME") or Path(env.get("HOME", "~")).expanduser() / ".cache")
    return cache / "snorkel-hil" / "rerun-config"


def rerun_executable() -> str:
    """The `rerun` viewer binary of the installed rerun-sdk (rerun-cli's), else the one on PATH."""
    try:
        import rerun_cli  # type: ignore[import-untyped]

        bundled = Path(rerun_cli.__file__).parent / "rerun"
        if bundled.is_file():
            return str(bundled)
    except ImportError:
        pass
    exe = shutil.which("rerun")
    if exe is None:
        raise LogError("review: cannot find the `rerun` executable on PATH (it comes with rerun-sdk)")
    return exe


def analytics_disabled_env(env: Mapping[str, str] | None = None) -> dict[str, str]:
    """The environment overrides under which the viewer has analytics off (created on first use)."""
    home = private_config_home(env)
    config = home / "rerun" / "analytics.json"
    if not _disabled(config):
        home.mkdir(parents=True, exist_ok=True, mode=0o700)
        base = dict(os.environ if env is None else env)
        run_env = {**base, "XDG_CONFIG_HOME": str(home), "XDG_DATA_HOME": str(home / "data")}
        run_env.pop("FORCE_RERUN_ANALYTICS", None)
        try:
            r = subprocess.run(
                [rerun_executable(), "analytics", "disable"], env=run_env, capture_output=True, text=True, timeout=60
            )
        except (OSError, subprocess.TimeoutExpired) as err:
            raise LogError(f"review: `rerun analytics disable` failed: {err}") from err
        if r.returncode != 0 or not _disabled(config):
            raise LogError(
                f"review: `rerun analytics disable` did not write {config} "
                f"(exit {r.returncode}: {r.stderr.strip()[-300:]})"
            )
    return {"XDG_CONFIG_HOME": str(home)}


def _disabled(config: Path) -> bool:
    try:
        return json.loads(config.read_text()).get("analytics_enabled") is False
    except (OSError, ValueError, AttributeError):
        return False


@contextmanager
def viewer_environment(opt_in: bool) -> Iterator[dict[str, str]]:
    """While spawning the viewer: analytics off unless ``opt_in`` (then the environment as is).

    The spawned process inherits this process's environment, so the overrides are set on it for
    the duration of the spawn only and restored after.
    """
    overrides: dict[str, str] = {} if opt_in else analytics_disabled_env()
    saved = {k: os.environ.get(k) for k in (*overrides, "FORCE_RERUN_ANALYTICS")}
    try:
        os.environ.update(overrides)
        if not opt_in:
            os.environ.pop("FORCE_RERUN_ANALYTICS", None)
        yield overrides
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
