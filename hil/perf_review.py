"""`snorkel-hil perf --suite log`, the review part: how long `snorkel-hil review` takes for a
10-minute run log.

The log is a real one: a 600 s in-process run of ``sine-yaw-demo`` (its duration stretched to 10
minutes) recorded with :class:`hil.run_log.InprocLog`, so it holds every channel a run writes
(control, thrusters, nodes, mode, events, truth at every control instant, every CAN frame).  The
review is a station program, so it is measured as one: `snorkel-hil review LOG --rrd OUT
--no-spawn` in a process of its own.  Two figures:

- ``review_s_per_10min``: the seconds the review itself reports (read + build + write .rrd), the
  figure the suite has always given;
- ``review_process_wall_s_per_10min``: the process's wall time, interpreter start and imports
  included (what an engineer waits for).
"""

from __future__ import annotations

import re
import subprocess
import tempfile
import time
from pathlib import Path

SCENARIO = "sine-yaw-demo"
DURATION_S = 600.0
_REPORTED = re.compile(r" in (\d+(?:\.\d+)?) s\b")


def write_ten_minute_log(path: Path) -> int:
    """Record a 10-minute in-process run to ``path``; the number of control steps."""
    from hil.run_log import InprocLog
    from hil.runner import Bench, run_inproc

    bench = Bench.load(SCENARIO)
    bench.scenario = bench.scenario.model_copy(update={"duration_s": DURATION_S})
    log = InprocLog(bench, path)
    if log.queue is None:
        raise RuntimeError(f"perf log: cannot write {path}")
    try:
        _record, info = run_inproc(bench, on_output=log.on_output, on_frame=log.on_frame)
    finally:
        log.close(locals().get("info"))
    return bench.n_steps


def review_seconds_for_10min(folder: str | None = None) -> dict[str, float]:
    """Time `snorkel-hil review` on a 10-minute run log (seconds, see the module docstring)."""
    from hil.transport.bus_run import snorkel_command

    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        log = Path(tmp) / "ten-minutes.mcap"
        write_ten_minute_log(log)
        t0 = time.perf_counter()
        r = subprocess.run(
            snorkel_command() + ["review", str(log), "--rrd", str(Path(tmp) / "ten-minutes.rrd"), "--no-spawn"],
            capture_output=True,
            text=True,
            timeout=300,
        )
        wall = time.perf_counter() - t0
    found = _REPORTED.search(r.stdout)
    if r.returncode != 0 or found is None:
        raise RuntimeError(
            f"perf log: `snorkel-hil review` failed (exit {r.returncode}): "
            f"{(r.stderr.strip() or r.stdout.strip())[-300:]}"
        )
    return {"review_s_per_10min": float(found.group(1)), "review_process_wall_s_per_10min": wall}
