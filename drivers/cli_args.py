"""argparse types every package's commands share: bounded numbers, so NaN, +-inf, a negative
count or an out-of-range value is a usage error naming the option (drivers/cli.py: exit 2)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import Any


def _bounded(
    name: str, convert: Callable[[str], Any], within: Callable[[Any], bool], want: str, bounds: tuple
) -> Callable[[str], Any]:
    """An argparse type: ``convert(text)`` that ``within`` accepts, else a usage error saying
    what was wanted (argparse prefixes the option); ``bounds`` kept for the property tests."""

    def parse(text: str) -> Any:
        try:
            value = convert(text)
        except ValueError:
            value = None
        if value is None or not within(value):
            raise argparse.ArgumentTypeError(f"expected {want}, but got {text!r}")
        return value

    parse.__name__ = name  # argparse names the type in "invalid <name> value" fallbacks
    parse.bounds = bounds  # type: ignore[attr-defined]
    return parse


def number(
    lo: float | None = None, hi: float | None = None, *, lo_open: bool = False, hi_open: bool = False
) -> Callable[[str], float]:
    """argparse type: a finite float within [lo, hi] (open ends where asked); NaN, +-inf and
    out-of-range values are usage errors."""
    left, right = "(" if lo_open else "[", ")" if hi_open else "]"
    low, high = "-inf" if lo is None else f"{lo:g}", "inf" if hi is None else f"{hi:g}"

    def within(v: float) -> bool:
        return (
            math.isfinite(v)
            and (lo is None or (v > lo if lo_open else v >= lo))
            and (hi is None or (v < hi if hi_open else v <= hi))
        )

    return _bounded(
        "number", float, within, f"a finite number in {left}{low}, {high}{right}", (lo, hi, lo_open, hi_open)
    )


def integer(lo: int, hi: int | None = None) -> Callable[[str], int]:
    """argparse type: an integer (a count, a port) within [lo, hi]."""
    return _bounded(
        "integer",
        int,
        lambda v: v >= lo and (hi is None or v <= hi),
        f"an integer in [{lo}, {'inf' if hi is None else hi}]",
        (lo, hi),
    )
