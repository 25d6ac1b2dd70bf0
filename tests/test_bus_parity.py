"""Every paper experiment, AFSM on its test DOF: `run --transport lockstep` over the bus gives the
same metrics as the in-process run (hil.runner.run_scenario), exactly (same kernels, same order).

The lockstep run is the real CLI: `snorkel-hil run NAME --transport lockstep --bus TRANSPORT --json`
re-executes itself into a private namespace (udp) and starts world and vehicle as processes.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_bus_rig import ENV, ROOT, TRANSPORT, needs_bus, say_transport, snorkel  # noqa: E402

from hil.config import load_scenario, scenario_names  # noqa: E402
from hil.runner import run_scenario  # noqa: E402

PAPER = [n for n in scenario_names() if n.startswith("paper-")]


def test_there_are_paper_experiments():
    assert len(PAPER) >= 5, PAPER


@pytest.mark.hil
@needs_bus
@pytest.mark.parametrize("name", PAPER, ids=[f"{TRANSPORT}-{n}" for n in PAPER])
def test_lockstep_matches_inproc(name, record_property):
    ctl = f"{load_scenario(name).test_dof}=afsm"
    say_transport(record_property, f"{name} {ctl}")
    p = subprocess.run(
        snorkel() + ["run", name, "--controller", ctl, "--transport", "lockstep", "--bus", TRANSPORT, "--json"],
        capture_output=True,
        text=True,
        env=ENV,
        cwd=ROOT,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr
    bus = json.loads(p.stdout)
    ref = run_scenario(name, ctl)
    assert bus["transport"] == f"lockstep-{TRANSPORT}"
    assert bus["bus_frames"] > 0
    record_property("bus_frames", bus["bus_frames"])
    record_property("lockstep_wall_s", bus["wall_s"])
    assert bus["dofs"].keys() == ref["dofs"].keys()
    worst = 0.0
    for dof, m in ref["dofs"].items():
        assert bus["dofs"][dof].keys() == m.keys()
        for k, v in m.items():
            worst = max(worst, abs(bus["dofs"][dof][k] - v))
            assert bus["dofs"][dof][k] == v, (dof, k)
    record_property("max_abs_diff", worst)
    print(f"{name}: max |lockstep - inproc| = {worst:.3g}, wall {bus['wall_s']:.2f} s, {bus['bus_frames']} frames")
