"""hil/transport/fork_launch.py: `run`'s sides as forks of it (their results: tests/test_bus_parity.py,
lockstep = in-process exactly; their signals: tests/test_bus_rig.py)."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading

import pytest

from hil.errors import SnorkelError
from hil.transport.fork_launch import ForkedChild


def test_fork_launch_is_refused_from_a_process_with_other_threads(tmp_path) -> None:
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        with pytest.raises(SnorkelError, match="2 threads"):
            ForkedChild(["world", "paper-5.1-square"], tmp_path / "world.stderr")
    finally:
        stop.set()
        t.join()
    assert not (tmp_path / "world.stderr").exists()  # nothing started


def test_a_forked_side_exits_with_its_commands_code_and_its_error_in_its_stderr_file(tmp_path) -> None:
    # in a fresh single-threaded interpreter, as `snorkel-hil run` is when it launches
    script = textwrap.dedent(
        f"""
        import sys
        from pathlib import Path
        from hil.transport.fork_launch import ForkedChild
        bad = ForkedChild(["world", "no-such-scenario"], Path({str(tmp_path / "bad.stderr")!r}))
        ok = ForkedChild(["world", "--help"], Path({str(tmp_path / "help.stderr")!r}))
        print(bad.wait(60), ok.wait(60), bad.poll(), bad.returncode)
        """
    )
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["2", "0", "2", "2"]  # usage error (README, exit codes); --help: 0
    err = (tmp_path / "bad.stderr").read_text()
    assert "snorkel-hil world: error:" in err and "no-such-scenario" in err and "Traceback" not in err
    assert (tmp_path / "help.stderr").read_text() == ""  # --help went to stdout (/dev/null), not stderr
