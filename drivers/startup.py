"""A process's loading (imports, the DBC codec, the compiled kernels) with Python's cyclic garbage
collector paused.

Loading makes objects that live as long as the process: modules, classes, functions, the
configs' models. Each of its allocations counts towards the collector's next pass, and every
pass walks the young objects again, then the older ones, though none of them is garbage: on a
`snorkel-hil run` that was 0.07-0.16 s of its 0.5-0.6 s of loading before the first SYNC
(docs/performance.md, "2026-12-25, fifth session: the collector paused while a process loads"). So the collector is
paused while a process loads; at the end, what loading left alive is frozen out of its view
(``gc.freeze``: moved to a generation it never walks, Python's own advice for a parent that
forks: https://docs.python.org/3/library/gc.html#gc.freeze) and the collector runs again,
for the objects the command itself makes.

What loading left as garbage is frozen with the rest and stays until the process ends: no
collection runs before the freeze, since one would cost about what the pause saves (0.05-0.1 s).
Measured on `run`'s fork preload: ~57 000 of its ~185 000 objects, with no difference in the
process's RSS (0.3 MiB); where the kernels compile instead of loading from numba's cache (the
first run after an install that did not compile them, or a cache miss), the compiler's garbage
too: ~25 MiB more peak RSS in that one process.
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator


@contextlib.contextmanager
def loading() -> Iterator[None]:
    """The cyclic collector paused inside, then the survivors frozen and the collector as it was
    (nested uses pause once and restore once: an inner one leaves it paused for the outer)."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.freeze()
            gc.enable()
