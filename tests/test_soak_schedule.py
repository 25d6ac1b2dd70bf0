"""The soak's schedule (hil/soak_schedule.py, pure): seeded, complete, and shaped around the
failsafe as the soak's checks need it."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from drivers.nodes import FAULT_KINDS
from hil import soak_schedule as S

DOFS = ("surge", "heave", "yaw")
CONTROLLERS = ("pi", "sm", "afsm", "afsm_aw")
PRESETS = ("paper-5.1-square", "paper-5.3-square")
FAILSAFE_S, LEASE_S = 1.0, 0.5


def build(duration_s: float = 180.0, seed: int = 1) -> S.Schedule:
    return S.build(
        duration_s, seed, dofs=DOFS, controllers=CONTROLLERS, presets=PRESETS, failsafe_s=FAILSAFE_S, lease_s=LEASE_S
    )


def test_the_same_seed_gives_the_same_schedule_and_another_seed_another():
    assert build(seed=3) == build(seed=3)
    assert build(seed=3).commands != build(seed=4).commands


def test_one_command_every_50_ms_with_every_due_one_in_order():
    sch = build()
    ts = [c.at_s for c in sch.commands]
    steps = [round(b - a, 3) for a, b in zip(ts, ts[1:])]
    assert set(steps) == {0.05}
    assert sch.commands[0].kind == "arm" and sch.commands[-1].why == "disarm_at_end"


def test_a_three_minute_schedule_holds_every_fault_kind_and_every_kind_of_item():
    sch = build(180.0)
    kinds = {c.fields["kind"] for c in sch.commands if c.kind == "inject_fault" and c.why.startswith("fault_")}
    assert kinds == set(FAULT_KINDS)
    counts = sch.counts()
    for why in ("controller", "bad_input", "marker", "gain", "rearm_after_cut"):
        assert counts.get(why, 0) > 0, why
    assert counts.get("preset", 0) + counts.get("reference", 0) >= 10
    assert counts["cut_long"] >= 2 and counts["cut_short"] >= 2 and counts["bad_frame_bursts"] >= 20
    # a controller switch per DOF every 3-6 s
    for dof in DOFS:
        at = [c.at_s for c in sch.commands if c.why == "controller" and c.fields["dof"] == dof]
        assert all(2.9 <= b - a <= 6.2 for a, b in zip(at, at[1:])), dof


def test_thruster_faults_go_to_thrusters_and_bad_inputs_are_all_bad():
    sch = build(600.0)
    for c in sch.commands:
        if c.kind == "inject_fault" and c.fields["kind"].startswith("prop_") and c.why != "bad_input":
            assert c.fields["node"] in S.THRUSTER_NODES
    bad = [c for c in sch.commands if c.why == "bad_input"]
    assert bad and all(c.expect_applied is False for c in bad)


def test_cuts_alternate_short_below_the_lease_and_long_beyond_the_failsafe_each_with_a_rearm():
    sch = build(600.0)
    assert [c.long for c in sch.cuts] == [i % 2 == 1 for i in range(len(sch.cuts))]
    for c in sch.cuts:
        if c.long:
            assert c.duration_s > FAILSAFE_S + LEASE_S + 0.7
        else:
            assert 0.1 < c.duration_s < LEASE_S
    rearms = [c.at_s for c in sch.commands if c.why == "rearm_after_cut"]
    assert len(rearms) == len(sch.cuts)
    assert all(r > c.restore_s for r, c in zip(rearms, sch.cuts))


def test_disarm_windows_keep_clear_of_cuts():
    sch = build(900.0)
    assert sch.disarmed
    for a, b in sch.disarmed:
        for c in sch.cuts:
            assert b < c.at_s - 1.0 or a > c.restore_s + 5.0


@pytest.mark.parametrize("bad", [math.nan, math.inf, 5.0, -1.0])
def test_a_soak_too_short_or_not_finite_is_refused(bad):
    with pytest.raises(ValueError, match="soak duration"):
        build(bad)


def test_the_default_warm_up_is_a_third_of_the_run_held_between_one_and_five_minutes():
    from hil.soak import MIN_MINUTES, WARMUP_MIN_S, Soak, default_warmup_s

    assert [default_warmup_s(m * 60.0) for m in (2, 3, 6, 9, 15, 30, 1440)] == [60, 60, 120, 180, 300, 300, 300]
    # the shortest soak the command takes is judged for as long as its warm-up, after it
    assert MIN_MINUTES * 60.0 - default_warmup_s(MIN_MINUTES * 60.0) >= WARMUP_MIN_S
    assert Soak(3, 7, log=Path("unused.mcap")).warmup_s == 60.0  # make test's soak
    assert Soak(3, 7, log=Path("unused.mcap"), warmup_s=10.0).warmup_s == 10.0  # --warmup-s as given
