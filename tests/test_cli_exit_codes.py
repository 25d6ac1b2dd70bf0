"""`snorkel-hil` exit codes: 0 success, 1 runtime error, 2 usage error (README, "Exit codes").

In-process through drivers.cli.main (no bus: inproc runs, log files, the tether's option checks), so
each case is cheap; the one-line message must name what was wrong.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from drivers.cli import EXIT_OK, EXIT_RUNTIME, EXIT_USAGE, main


def _last_line(capsys) -> str:
    return capsys.readouterr().err.strip().splitlines()[-1]


def test_negative_seed_is_a_usage_error_naming_the_option(capsys):
    assert main(["run", "paper-5.1-square", "--seed", "-1"]) == EXIT_USAGE
    err = _last_line(capsys)
    assert "--seed" in err and "expected an integer >= 0" in err and "internal error" not in err


@pytest.mark.parametrize(
    "argv, named",
    [
        (["run", "no-such-scenario"], "no-such-scenario"),
        (["run", "paper-5.1-square", "--controller", "bogus"], "--controller"),
        (["run", "paper-5.1-square", "--plant", "no-such-plant"], "no-such-plant"),
        (["run", "paper-5.1-square", "--seed", "x"], "--seed"),
        (["run"], "SCENARIO"),
        (["paper", "--plant", "no-such-plant"], "no-such-plant"),
        (["perf", "--suite", "nope"], "--suite"),
        (
            ["tether", "--listen", "tcp/127.0.0.1:0", "--forward", "tcp/127.0.0.1:9", "--schedule", "1:boom"],
            "--schedule",
        ),
        (["tether", "--listen", "tcp/127.0.0.1:0", "--forward", "tcp/127.0.0.1:9", "--loss", "2"], "loss"),
        (["tether", "--listen", "nowhere", "--forward", "tcp/127.0.0.1:9"], "'nowhere'"),
        (["log", "export-can", "a.mcap", "out.unknown"], "--format"),
        # bench (--bus vcan: no namespace to enter; every check runs before any process starts)
        (["bench", "--bus", "vcan", "--headless", "--seed", "-1"], "--seed"),
        (["bench", "--bus", "vcan", "--headless", "--secrets", "s", "--insecure"], "--secrets and --insecure"),
        (["bench", "--bus", "vcan", "--headless", "--tether-listen", "tcp/127.0.0.1:7000"], "--tether-listen"),
        (["bench", "--bus", "vcan", "--headless", "--scenario", "no-such-scenario"], "no-such-scenario"),
        (["bench", "--bus", "vcan", "--headless", "--telemetry-hz", "0"], "--telemetry-hz"),
        (
            ["record", "--vehicle", "v", "--connect", "tcp/127.0.0.1:9", "--out", "x.mcap", "--wait-vehicle-s", "-1"],
            "--wait-vehicle-s",
        ),
        (["station", "--measure-s", "0"], "--measure-s"),
        (["no-such-command"], None),
    ],
)
def test_wrong_command_lines_exit_2_with_a_message_naming_it(capsys, argv, named):
    assert main(argv) == EXIT_USAGE
    if named is not None:
        err = _last_line(capsys)
        assert named in err and "internal error" not in err, err


def test_a_missing_or_damaged_log_is_a_runtime_error(tmp_path: Path, capsys):
    assert main(["log", "info", str(tmp_path / "missing.mcap")]) == EXIT_RUNTIME
    assert "no such file" in _last_line(capsys)
    (tmp_path / "bad.mcap").write_bytes(b"not mcap")
    assert main(["log", "check", str(tmp_path / "bad.mcap")]) == EXIT_RUNTIME
    assert "not an MCAP file" in _last_line(capsys)


def test_help_exits_0(capsys):
    assert main(["run", "--help"]) == EXIT_OK
    assert "SCENARIO" in capsys.readouterr().out


def test_a_successful_run_exits_0(capsys):
    assert main(["run", "paper-5.1-square", "--seed", "3", "--json"]) == EXIT_OK
    assert '"seed": 3' in capsys.readouterr().out


def test_a_closed_stdout_pipe_ends_the_command_quietly_with_1():
    """`snorkel-hil ... | head -1`: the reader goes away before the output is written; the command ends
    as Unix tools do on a closed pipe (exit 1, nothing on stderr), not with an "internal error"."""
    import os
    import subprocess
    import sys

    argv = [sys.executable, "-m", "drivers.cli", "run", "paper-5.1-square", "--seed", "3", "--json"]
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader is gone before the command writes
    try:
        gone = subprocess.run(argv, stdout=write_end, stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write_end)
    assert (gone.returncode, gone.stderr) == (EXIT_RUNTIME, ""), gone.stderr
    kept = subprocess.run(argv, capture_output=True, text=True, timeout=120)  # the same with a reader
    assert kept.returncode == EXIT_OK and '"seed": 3' in kept.stdout, kept.stderr
