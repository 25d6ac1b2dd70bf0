"""The suite's own layout (tests/conftest.py): a test file renamed or removed must not silently
fall out of the pass it belongs to, or out of the longest-first order of its pass."""

from __future__ import annotations

from pathlib import Path

from conftest import LONG_FIRST, REALTIME_FILES, SOAK_FILE

HERE = Path(__file__).parent


def test_every_file_named_by_the_pass_lists_exists() -> None:
    named = {*REALTIME_FILES, *LONG_FIRST, SOAK_FILE}
    missing = sorted(n for n in named if not (HERE / n).is_file())
    assert not missing, f"tests/conftest.py names test files that do not exist: {missing}"


def test_the_longest_first_order_names_each_file_once() -> None:
    assert len(LONG_FIRST) == len(set(LONG_FIRST))
