"""`perf --suite jit`: what numba's compilation costs and that cached runs do not pay it (issue 13).

jit_compile_s             hil.kernel.warm_up() in a fresh process with an empty numba cache
                          (NUMBA_CACHE_DIR pointing at a new directory): the first run after install
jit_cached_load_s         the same in a second fresh process, same cache: every later run
paper_fresh_cache_wall_s  `snorkel-hil paper --json` wall time with an empty cache (a fresh clone's
                          first `paper`: its workers compile), target <= 30 s
paper_filled_cache_wall_s the same command right after, cache filled (the baseline of the above)
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

from hil.transport.bus_run import snorkel_command

WARM = "from hil.kernel import warm_up; print(warm_up())"


def _timed(cmd: list[str], env: dict[str, str], what: str, timeout: float = 120.0) -> tuple[float, str]:
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"perf jit: {what} failed ({p.returncode}): {p.stderr.strip()[-500:]}")
    return wall, p.stdout


def run() -> dict[str, float]:
    with tempfile.TemporaryDirectory(prefix="snorkel-numba-cache-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        env.pop("NUMBA_DISABLE_JIT", None)
        _, first = _timed([sys.executable, "-c", WARM], env, "compiling the kernels")
        _, again = _timed([sys.executable, "-c", WARM], env, "loading the cached kernels")
    with tempfile.TemporaryDirectory(prefix="snorkel-numba-cache-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        env.pop("NUMBA_DISABLE_JIT", None)
        fresh, _ = _timed(snorkel_command() + ["paper", "--json"], env, "paper with an empty cache")
        cached, _ = _timed(snorkel_command() + ["paper", "--json"], env, "paper with the cache filled")
    return {
        "jit_compile_s": float(first.strip()),
        "jit_cached_load_s": float(again.strip()),
        "paper_fresh_cache_wall_s": fresh,
        "paper_filled_cache_wall_s": cached,
    }
