"""Damaged-log campaign, short (hil/damaged_logs.py; the long one is documented in
docs/reliability.md): a real log from a lockstep bench run, truncated at record boundaries and
random offsets and with bytes flipped inside its chunk, through every log reader: each ends with
a correct partial result (exit 0; a recovered file passes `log check`) or a clear error (exit 1),
never a traceback, an internal error or a hang."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hil.damaged_logs import READERS, campaign, record_boundaries

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.timeout(240)


@pytest.fixture(scope="module")
def real_log(tmp_path_factory) -> Path:
    log = tmp_path_factory.mktemp("damaged") / "fault-can.mcap"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "drivers.cli",
            "bench",
            "--headless",
            "--transport",
            "lockstep",
            "--scenario",
            "fault-can",
            "--insecure",
            "--log",
            str(log),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=180,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    return log


def test_every_reader_survives_cuts_and_flips_of_a_real_log(real_log, monkeypatch):
    monkeypatch.setenv("SNORKEL_NETNS", "1")  # the readers open no bus
    data = real_log.read_bytes()
    n_records = len(record_boundaries(data))
    assert n_records >= 20
    rep = campaign(real_log, n_random=5, n_flips=8, seed=7, timeout_s=60.0, every_boundary=3)
    assert rep.failures == [], rep.failures[:5]
    assert rep.variants == {"boundary": -(-n_records // 3), "random": 5, "flip": 8}
    assert rep.runs == sum(rep.variants.values()) * len(READERS)
    # something was readable and something was refused: the campaign is not vacuous
    assert rep.per_reader["recover"].get("ok", 0) > 0
    assert rep.per_reader["check"].get("error", 0) == sum(rep.variants.values())  # all damaged
