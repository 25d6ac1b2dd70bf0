"""`perf --suite replay` (issue 12): how fast a 160 s lockstep log replays, beside what bounds it.

One lockstep log of paper-5.1-square with AFSM on every DOF is recorded first (`run --transport
lockstep --log`, a subprocess: it enters its own network namespace for the udp bus).  Then, in
this process, each figure the best of ``repeats`` (the machine is shared):

- ``replay_realtime_factor``: simulated seconds per wall second of the whole replay (read the log,
  build the software, run 1600 steps, compare every frame): `snorkel-hil replay LOG` minus start-up;
- ``replay_loop_realtime_factor``: the vehicle loop and the comparison only (the log already read);
- ``replay_read_ceiling_factor``: the raw read of the log's CAN channel (drivers.logread.iter_lean
  without protobuf decoding: chunks decompressed, Message records cut): no replay that reads this
  file with this reader can be faster;
- ``replay_read_decoded_factor``: the same channel decoded (CanFrame), as replay reads it;
- ``replay_read_mcap_lib_factor``: the raw read through mcap's own reader (records only, no
  decoding), what replay used before iter_lean;
- ``replay_inproc_closed_loop_factor`` (also ``replay_realtime_factor_baseline``): the baseline,
  the same scenario run in-process with the plant (hil.runner.run_inproc).
Target: replay_realtime_factor >= 300.
"""

from __future__ import annotations

import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

SCENARIO = "paper-5.1-square"
CONTROLLER = "afsm"


def _best(fn: Any, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def record_log(path: Path, scenario: str = SCENARIO, controller: str = CONTROLLER) -> None:
    from hil.transport.bus_run import snorkel_command

    p = subprocess.run(
        snorkel_command()
        + ["run", scenario, "--controller", controller, "--transport", "lockstep", "--log", str(path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if p.returncode != 0:
        raise RuntimeError(f"perf replay: recording the lockstep log failed ({p.returncode}): {p.stderr[-600:]}")


def run(repeats: int = 3) -> dict[str, Any]:
    from mcap.reader import SeekingReader

    from drivers import logread
    from drivers.can_codec import CanCodec
    from hil.replay.engine import replay, replay_one
    from hil.replay.settings import settings_for
    from hil.replay.source import read_log
    from hil.runner import Bench, run_inproc

    with tempfile.TemporaryDirectory(prefix="snorkel-perf-replay-") as d:
        log = Path(d) / "lockstep.mcap"
        record_log(log)
        can_topic = next(c.topic for c in logread.info(log).channels if c.schema_name.endswith("CanFrame"))

        def mcap_lib_read() -> None:
            with open(log, "rb") as f:
                for _ in SeekingReader(f).iter_messages(topics=[can_topic], log_time_order=False):
                    pass

        def raw_read() -> None:
            for _ in logread.iter_lean(log, [can_topic], decode=False):
                pass

        def decoded_read() -> None:
            for _ in logread.iter_lean(log, [can_topic]):
                pass

        results: list[Any] = []

        def whole() -> None:
            results.append(replay_one(log))

        codec = CanCodec()
        recorded = read_log(log, codec.frame_ids_sent_by("vehicle"))

        def loop_only() -> None:
            replay(recorded, settings_for(recorded), codec)

        def closed_loop() -> None:
            run_inproc(Bench.load(SCENARIO, CONTROLLER))

        t_raw = _best(raw_read, repeats)
        t_dec = _best(decoded_read, repeats)
        t_lib = _best(mcap_lib_read, repeats)
        t_whole = _best(whole, repeats)
        t_loop = _best(loop_only, repeats)
        t_inproc = _best(closed_loop, repeats)
        r = results[-1]
        sim = r.sim_s
        if r.mismatches or not r.exact:
            raise RuntimeError(f"perf replay: the lockstep log did not replay exactly ({r.mismatches} mismatches)")
        return {
            "replay_realtime_factor": sim / t_whole,
            "replay_wall_s": t_whole,
            "replay_loop_realtime_factor": sim / t_loop,
            "replay_read_ceiling_factor": sim / t_raw,
            "replay_read_ceiling_s": t_raw,
            "replay_read_decoded_factor": sim / t_dec,
            "replay_read_decoded_s": t_dec,
            "replay_read_mcap_lib_factor": sim / t_lib,
            "replay_read_mcap_lib_s": t_lib,
            "replay_inproc_closed_loop_factor": sim / t_inproc,
            "replay_realtime_factor_baseline": sim / t_inproc,  # the in-process closed loop, this run
            "replay_frames_compared": r.frames_compared,
            "replay_steps": r.steps,
            "replay_target_factor": 300.0,
        }
