"""Bad numbers on the command line: every numeric option of every command, given NaN, +-inf, a
negative count or a value outside its range, exits 2 with a message naming the option, and the
command never runs (nothing applied).  Hypothesis draws the values from each option's own bounds."""

from __future__ import annotations

import argparse
import importlib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drivers.cli import EXIT_USAGE, commands, main
from hil.commands.common import seed_arg

# the required arguments of each command (valid), so only the option under test is wrong
REQUIRED = {
    "run": ["paper-5.1-square"],
    "world": ["paper-5.1-square"],
    "vehicle": ["paper-5.1-square"],
    "node": ["gyro", "paper-5.1-square", "--bench-port", "9"],
    "campaign": ["x.toml"],
    "tether": ["--listen", "tcp/127.0.0.1:7448", "--forward", "tcp/127.0.0.1:7447"],
    "log": ["info", "x.mcap"],
    "review": ["x.mcap"],
    "record": ["--vehicle", "v", "--connect", "tcp/127.0.0.1:1", "--out", "x.mcap"],
    "sil": ["--vehicle-id", "v", "--link-listen", "tcp/127.0.0.1:1"],
}


#: subcommand -> its module (the snorkel_hil.commands entry points: hil's and station's)
COMMANDS = {name: ep.value.partition(":")[0] for name, ep in commands().items()}


def _parser(cmd: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser()
    importlib.import_module(COMMANDS[cmd]).add_arguments(p)
    return p


def numeric_options() -> list[tuple[str, str, object]]:
    out = []
    for cmd in COMMANDS:
        for a in _parser(cmd)._actions:
            if a.option_strings and (a.type in (int, float) or a.type is seed_arg or hasattr(a.type, "bounds")):
                out.append((cmd, a.option_strings[-1], a.type))
    return out


OPTIONS = numeric_options()


def test_every_numeric_option_has_a_bounded_type():
    # a bare type=float accepts 'nan' and 'inf'; a bare type=int accepts any negative count
    bare = [f"{c} {o}" for c, o, t in OPTIONS if t in (int, float)]
    assert not bare, f"options without bounds: {bare}"
    assert len(OPTIONS) >= 40


def _bad_values(typ) -> st.SearchStrategy[str]:
    specials = st.sampled_from(["nan", "NaN", "inf", "-inf", "Infinity", "1e999", "", "abc", "0x10"])
    if typ is seed_arg:
        return st.one_of(specials, st.integers(max_value=-1).map(str))
    b = typ.bounds
    if len(b) == 2:  # integer(lo, hi)
        lo, hi = b
        outside = st.integers(max_value=lo - 1)
        if hi is not None:
            outside = st.one_of(outside, st.integers(min_value=hi + 1))
        return st.one_of(specials, outside.map(str), st.sampled_from(["1.5", "nan"]))
    lo, hi, lo_open, hi_open = b
    parts = [specials]
    if lo is not None:
        parts.append(st.floats(max_value=lo, exclude_max=not lo_open, allow_nan=False, allow_infinity=False).map(repr))
    if hi is not None:
        parts.append(st.floats(min_value=hi, exclude_min=not hi_open, allow_nan=False, allow_infinity=False).map(repr))
    return st.one_of(*parts)


@pytest.fixture
def never_run(monkeypatch):
    monkeypatch.setenv("SNORKEL_NETNS", "1")  # no re-exec into a namespace: parsing is under test
    ran = []
    for cmd, mod in COMMANDS.items():
        monkeypatch.setattr(importlib.import_module(mod), "run", lambda args, cmd=cmd: ran.append(cmd) or 0)
    return ran


@pytest.mark.parametrize(("cmd", "option", "typ"), OPTIONS, ids=[f"{c}{o}" for c, o, _ in OPTIONS])
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_a_bad_number_exits_2_naming_the_option_and_nothing_runs(cmd, option, typ, data, never_run, capsys):
    value = data.draw(_bad_values(typ))
    argv = [cmd, *REQUIRED.get(cmd, []), f"{option}={value}"]
    assert main(argv) == EXIT_USAGE
    err = capsys.readouterr().err
    assert option in err and "Traceback" not in err
    assert never_run == []


@pytest.mark.parametrize(("cmd", "option", "typ"), OPTIONS, ids=[f"{c}{o}" for c, o, _ in OPTIONS])
def test_a_value_inside_the_bounds_is_accepted(cmd, option, typ, never_run):
    if typ is seed_arg:
        good = "0"
    elif len(typ.bounds) == 2:
        good = str(typ.bounds[0])
    else:
        lo, hi, lo_open, _ = typ.bounds
        mid = (lo + (hi - lo) / 2) if lo is not None and hi is not None else (lo or 0.0) + (1.0 if lo_open else 0.0)
        good = repr(mid)
    assert main([cmd, *REQUIRED.get(cmd, []), f"{option}={good}"]) == 0
    assert never_run == [cmd]


@pytest.mark.parametrize(
    "argv",
    [
        ["tether", *REQUIRED["tether"], "--schedule", "nan:cut"],
        ["tether", *REQUIRED["tether"], "--schedule", "inf:restore"],
        ["tether", *REQUIRED["tether"], "--schedule", "-1:cut"],
    ],
)
def test_a_non_finite_or_negative_schedule_time_is_a_usage_error(argv, never_run, capsys):
    assert main(argv) == EXIT_USAGE
    assert "--schedule" in capsys.readouterr().err and never_run == []


def test_the_catch_all_rejects_a_non_finite_float_of_an_untyped_option(monkeypatch, capsys, never_run):
    mod = importlib.import_module(COMMANDS["perf"])
    orig = mod.add_arguments

    def add(p):
        orig(p)
        p.add_argument("--untyped-s", type=float, default=0.0)

    monkeypatch.setattr(mod, "add_arguments", add)
    assert main(["perf", "--untyped-s", "nan"]) == EXIT_USAGE
    assert "--untyped-s" in capsys.readouterr().err and never_run == []


@given(field=st.sampled_from(["at", "value", "duration"]), bad=st.sampled_from(["nan", "inf", "-inf", "-1"]))
def test_a_fault_option_with_a_bad_number_is_refused_naming_it(field, bad):
    from hil.errors import ConfigError
    from hil.faults import parse_fault

    parts = {"at": "5", "value": "0.5", "duration": "3"}
    if field == "value" and bad == "-1":
        bad = "nan"  # a negative bias is a valid fault
    parts[field] = bad
    assert parse_fault("5:gyro:bias:0.5:3").value == 0.5
    with pytest.raises(ConfigError, match=r"--fault"):
        parse_fault(f"{parts['at']}:gyro:bias:{parts['value']}:{parts['duration']}")
