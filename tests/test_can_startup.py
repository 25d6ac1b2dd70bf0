"""Bus commands enter the private namespace before loading anything heavy (hil/commands/early_netns.py).

`run --transport lockstep|realtime`, `bench`, `world`, `vehicle`, `candump` and `perf` on a udp bus
re-execute under `unshare --net` first; what was imported before that exec is paid twice. The test
replaces os.execvpe in a child interpreter and records which heavy modules are loaded at the exec.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from drivers import netns
from hil.commands.early_netns import needs_udp_netns

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(ROOT))
ENV.pop("SNORKEL_BUS", None)
ENV.pop(netns.ENV_MARK, None)
CAN_NS_OK = (
    os.geteuid() == 0 and subprocess.run(netns.private_netns_command(["true"]), capture_output=True).returncode == 0
)
HEAVY = ("numpy", "can", "pydantic", "cantools", "hil.runner", "hil.config", "hil.world")

PROBE = """
import json, os, sys
def fake_exec(file, args, env):
    print(json.dumps({"exec": args[-len(sys.argv[1:]):], "heavy": sorted(m for m in HEAVY if m in sys.modules)}))
    sys.stdout.flush()
    os._exit(0)
os.execvpe = fake_exec
from drivers.cli import main
sys.exit(main(sys.argv[1:]))
""".replace("HEAVY", repr(HEAVY))


def test_which_invocations_need_the_namespace(monkeypatch):
    monkeypatch.delenv("SNORKEL_BUS", raising=False)
    monkeypatch.setattr("hil.commands.early_netns._vcan", lambda channel="vcan0": False)
    assert needs_udp_netns("run", ["paper-5.1-square", "--transport", "lockstep"])
    assert needs_udp_netns("run", ["x", "--transport=realtime", "--bus", "auto"])
    assert not needs_udp_netns("run", ["paper-5.1-square"])  # inproc
    assert not needs_udp_netns("run", ["x", "--transport", "lockstep", "--bus", "vcan"])
    assert needs_udp_netns("world", ["x", "--bus", "udp", "--port", "4000"])
    assert not needs_udp_netns("world", ["x", "--bus", "udp", "--allow-lan"])
    assert not needs_udp_netns("vehicle", ["x", "--help"])
    assert needs_udp_netns("bench", ["--headless"])
    assert needs_udp_netns("candump", ["--port", "4000"])
    assert not needs_udp_netns("candump", ["--port", "4000", "--netns", "snorkel"])  # candump enters it itself
    assert needs_udp_netns("perf", ["--suite", "can"]) and not needs_udp_netns("perf", [])
    assert not needs_udp_netns("perf", ["--suite", "core"])
    assert not needs_udp_netns("paper", ["--json"])
    monkeypatch.setattr("hil.commands.early_netns._vcan", lambda channel="vcan0": True)
    assert not needs_udp_netns("run", ["x", "--transport", "lockstep"])  # auto -> vcan


@pytest.mark.skipif(not CAN_NS_OK or netns.in_private_netns(), reason="needs root + unshare, outside a namespace")
@pytest.mark.parametrize(
    "argv",
    [
        ["run", "paper-5.1-square", "--transport", "lockstep", "--bus", "udp", "--json"],
        ["world", "paper-5.1-square", "--bus", "udp", "--port", "45123"],
        ["vehicle", "paper-5.1-square", "--bus", "udp", "--port", "45123"],
    ],
    ids=lambda a: a[0],
)
def test_reexec_happens_before_heavy_imports(argv):
    p = subprocess.run(
        [sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=60
    )
    assert p.returncode == 0, p.stderr
    res = json.loads(p.stdout.strip().splitlines()[-1])
    assert res["exec"] == argv
    assert res["heavy"] == [], f"imported before the namespace re-exec: {res['heavy']}"
