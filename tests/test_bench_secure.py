"""`snorkel-hil bench` over its default secured link: TLS + usrpwd + the vehicle's default-deny ACL
(docs/link.md "Security").  The session script runs the real processes in a private namespace."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from netns_session import run_session

HERE = Path(__file__).resolve().parent

pytestmark = [
    pytest.mark.timeout(240),
    pytest.mark.skipif(shutil.which("unshare") is None, reason="needs unshare for a private namespace"),
]


def test_viewer_reads_but_cannot_command_and_plain_tcp_meets_nothing() -> None:
    out = run_session(HERE / "scripts" / "bench_secure_session.py", timeout_s=200)
    assert out["ok"], out.get("error", out.get("check_error", "")) + "\n" + out.get("traceback", "")
    assert out["tether_ep"].startswith("tls/")
    assert out["station_sees_vehicle"] and out["viewer_state_samples"] > 0
    # Zenoh drops the viewer's query on the vehicle's ingress: no reply, and the vehicle never saw it
    assert out["viewer_command"].startswith("LinkError") and "no reply" in out["viewer_command"]
    assert not any("viewer-was-here" in e for e in out["events"])
    assert out["station_marker"][0] and "MARKER: station-was-here" in out["events"]
    # the operator fault goes vehicle -> world over the world user's TLS session
    assert out["station_fault"][0], out["station_fault"]
    assert not out["plain_sees_vehicle"] and out["plain_state_samples"] == 0
    rec = out["recorded"]
    for kind in ("state", "control", "thrusters", "nodes", "mode", "truth", "can"):
        assert rec.get(kind, 0) > 0, (kind, rec)
    assert rec["state"] == rec["control"] == out["steps"]
    assert all(p["exit_code"] == 0 for p in out["processes"])


@pytest.mark.parametrize("insecure", [False, True])
def test_headless_bench_cli(tmp_path: Path, insecure: bool) -> None:
    log = tmp_path / "b.mcap"
    cmd = [
        sys.executable,
        "-m",
        "drivers.cli",
        "bench",
        "--headless",
        "--transport",
        "lockstep",
        "--scenario",
        "paper-5.1-square",
        "--json",
        "--log",
        str(log),
    ]
    cmd += ["--insecure"] if insecure else ["--secrets", str(tmp_path / "secrets")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=200, cwd=HERE.parent)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout)
    assert out["log"] == str(log) and log.exists()
    rec = out["recorded"]
    assert rec["state"] == rec["control"] == rec["truth"] > 1000 and rec["can"] > 0
    assert all(p["exit_code"] == 0 for p in out["processes"])
    assert (tmp_path / "secrets").exists() != insecure
