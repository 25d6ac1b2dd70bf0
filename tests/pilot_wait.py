"""Test support: wait, under Textual's Pilot, until a predicate on the app holds."""

from __future__ import annotations

import time


async def wait_until(pilot, predicate, timeout_s: float, what: str, steps: list | None = None) -> float:
    """Seconds until ``predicate()`` held (telemetry not there yet counts as not yet); AssertionError
    naming ``what`` after ``timeout_s``.  ``steps`` gets ``[what, seconds]`` appended."""
    t0 = time.monotonic()
    while True:
        try:
            if predicate():
                break
        except (AttributeError, StopIteration, TypeError, IndexError):  # telemetry not there yet
            pass
        if time.monotonic() - t0 > timeout_s:
            raise AssertionError(f"timed out after {timeout_s}s waiting for {what}")
        await pilot.pause(0.02)
    dt = time.monotonic() - t0
    if steps is not None:
        steps.append([what, round(dt, 3)])
    return dt
