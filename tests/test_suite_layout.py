"""The suite's own layout (tests/conftest.py): a test file renamed or removed must not silently
fall out of the pass it belongs to, or out of the longest-first order of its pass."""

from __future__ import annotations

import importlib
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import INPROCESS_FILES, LONG_FIRST, REALTIME_FILES, SOAK_FILE, OutOfProcess

HERE = Path(__file__).parent


def test_every_file_named_by_the_pass_lists_exists() -> None:
    named = {*REALTIME_FILES, *INPROCESS_FILES, *LONG_FIRST, SOAK_FILE}
    missing = sorted(n for n in named if not (HERE / n).is_file())
    assert not missing, f"tests/conftest.py names test files that do not exist: {missing}"


def test_the_longest_first_order_names_each_file_once() -> None:
    assert len(LONG_FIRST) == len(set(LONG_FIRST))


def test_no_file_is_both_in_process_and_real_time_or_the_soak() -> None:
    assert not INPROCESS_FILES & {*REALTIME_FILES, SOAK_FILE}

    # a file may also be real-time by its own pytestmark: then it would run in pass 2 and beside it
    def marks(name: str) -> list:
        m = getattr(importlib.import_module(name.removesuffix(".py")), "pytestmark", [])
        return m if isinstance(m, list) else [m]

    marked = sorted(n for n in INPROCESS_FILES if any(m.name == "realtime" for m in marks(n)))
    assert any(m.name == "realtime" for m in marks("test_replay_realtime.py"))  # how such a file says it
    assert not marked, f"in-process files marked real-time: {marked}"


def test_the_guard_refuses_a_child_process_and_a_socket_in_an_in_process_test(request, _inprocess_guard) -> None:
    # this file is in INPROCESS_FILES: the guard (conftest.py) is on for this test
    assert request.node.get_closest_marker("inprocess") is not None
    with pytest.raises(OutOfProcess, match="child process"):
        subprocess.run([sys.executable, "-c", "pass"], check=False)
    with pytest.raises(OutOfProcess, match="socket.connect"):
        socket.socket(socket.AF_INET, socket.SOCK_STREAM).connect(("127.0.0.1", 9))
    assert len(_inprocess_guard) == 2  # what the guard's teardown would fail this test on
    _inprocess_guard.clear()
