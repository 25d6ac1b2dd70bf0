"""Waiting in a Textual Pilot session for what the operator would see (station tests and scripts)."""

from __future__ import annotations

import time
from collections.abc import Callable


async def until(
    pilot, predicate: Callable[[], object], timeout_s: float, what: str, steps: list | None = None
) -> float:
    """Pause the pilot until ``predicate()`` is true; seconds waited.  Telemetry not yet there
    (AttributeError, StopIteration, TypeError) counts as not yet.  ``steps`` gets ``[what, s]``."""
    t0 = time.monotonic()
    while True:
        try:
            if predicate():
                break
        except (AttributeError, StopIteration, TypeError):  # telemetry not there yet
            pass
        if time.monotonic() - t0 > timeout_s:
            raise AssertionError(f"timed out after {timeout_s}s waiting for {what}")
        await pilot.pause(0.02)
    dt = time.monotonic() - t0
    if steps is not None:
        steps.append([what, round(dt, 3)])
    return dt
