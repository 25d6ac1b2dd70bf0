"""Compiled kernels of the hot path (issue 13): the plant's RK4 sub-steps and the AFSM law.

Every kernel is plain scalar Python under numba's `njit(cache=True)`: compiled to machine code
by LLVM (shipped in the llvmlite wheel, so no C compiler is needed) on the first call after
install, then loaded from numba's on-disk cache. With NUMBA_DISABLE_JIT=1 the same source runs
as ordinary Python: that is the oracle (tests/test_kernel_oracle.py), and the clear versions in
hil/plant.py and hil/controllers/afsm.py (law + adapt) are the reference the kernels are checked
against on random inputs.
"""

from __future__ import annotations

import os

from numba import njit

JIT_DISABLED = os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0")

__all__ = ["JIT_DISABLED", "njit"]


KERNELS = ("plant", "afsm")


def warm_up(*kernels: str) -> float:
    """Load (or, on the first run after install, compile) the named kernels (default: all of
    KERNELS) with the argument types the bench calls them with; returns the seconds it took. A
    process calls it for the kernels it uses while it waits for its peer anyway (the world for
    "plant" in world_loop, the vehicle for "afsm" in vehicle_loop), so no control step pays for it."""
    import time

    import numpy as np

    unknown = set(kernels) - set(KERNELS)
    if unknown:
        raise ValueError(f"warm_up: unknown kernels {sorted(unknown)} (expected some of {KERNELS})")
    kernels = kernels or KERNELS
    t0 = time.perf_counter()
    if "plant" in kernels:
        from hil.kernel.plant_rk4 import PARAMS, integrate

        integrate((1.0,) * len(PARAMS), (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0), (0.0,) * 4, (0.0,) * 4, 0.01, 1, 0.0)
    if "afsm" in kernels:
        from hil.fuzzy import FuzzyBasis, GaussianSet
        from hil.kernel.afsm_law import afsm_aw_step, afsm_step, pack_constants, pack_state

        basis = FuzzyBasis((GaussianSet("surge", (-1.0, 0.0, 1.0), 0.5),))
        consts = pack_constants((1.0, 1.0, 1.0, 1.0, 1.0, 10.0, 10.0, 0.1), basis, basis)
        state = pack_state(np.zeros(3), 0.0, np.ones(3), 3.0)
        afsm_step(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, consts, state, 0.1)
        afsm_aw_step(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, consts, state, 0.1, 1.0)  # afsm-aw's kernel
    return time.perf_counter() - t0
