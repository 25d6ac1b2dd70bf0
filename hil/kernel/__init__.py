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
