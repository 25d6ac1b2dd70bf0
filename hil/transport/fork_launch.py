"""Start `snorkel-hil SIDE ...` (world, vehicle, node) as a fork of this process.

A `snorkel-hil` process spends ~1.1 s of CPU before its first step (numba's import and the
refresh of its registries when the first cached kernel loads, the pydantic models, the DBC
codec, python-can) and a bus run starts two or more of them.  `run` pays that once instead:
``preload_children`` imports what the sides run, loads the kernels and builds the DBC codec in
the parent, and ``ForkedChild`` forks it and runs the same ``drivers.cli.main`` with the side's
arguments, as the exec'd process would (docs/performance.md, "Fork launch").

Fork only where the parent is single-threaded (a fork copies only the calling thread: a lock
another thread held would stay held in the child): the `run` command is, at the moment it
launches.  The operator bench (Zenoh, Textual threads) and the soak exec their children.  In
`ps` a forked side shows its parent's command line (`snorkel-hil run ...`) and its own name
(`snorkel-world`, `snorkel-vehicle`, `snorkel-node-NA`: ``ps -o comm``, ``top``; 15 bytes at most).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

from drivers.startup import loading
from hil.errors import SnorkelError


def preload_children() -> None:
    """Import, load and build in this process what world, vehicle and nodes need before their
    first step, so that each fork starts with it.  The collector is paused meanwhile and what
    was loaded frozen out of its view (drivers/startup.py): the forks then never walk it either."""
    with loading():
        import can.interfaces.udp_multicast  # noqa: F401 - the udp bus the sides open

        import hil.commands.procs  # noqa: F401
        import hil.transport.external_nodes  # noqa: F401
        import hil.transport.vehicle_loop  # noqa: F401
        import hil.transport.world_loop  # noqa: F401
        from drivers.can_codec import CanCodec
        from hil import kernel

        CanCodec()  # parsed once, kept in the module's cache
        kernel.warm_up()


#: prctl(2) option that sets the calling thread's name (/proc/PID/comm), linux/prctl.h
PR_SET_NAME = 15


def process_name(argv: list[str]) -> bytes:
    """The name a forked side goes by in ``ps -o comm`` and ``top``: ``snorkel-<side>[-<node>]``,
    cut to the 15 bytes the kernel keeps."""
    return "-".join(["snorkel", *argv[:2]] if argv[0] == "node" else ["snorkel", argv[0]]).encode()[:15]


def _name_this_process(name: bytes) -> None:
    import ctypes

    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_NAME, ctypes.c_char_p(name), 0, 0, 0)


def _child_main(argv: list[str], stderr_path: str) -> None:
    """In the fork: stdout to /dev/null, stderr to ``stderr_path``, the signals as a fresh
    process has them, then the command (its exit code is the process's)."""
    err = os.open(stderr_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(err, 2)
    os.close(err)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.close(null)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # drivers.cli.main installs its own
    signal.signal(signal.SIGINT, signal.default_int_handler)
    sys.argv = [sys.argv[0], *argv]
    _name_this_process(process_name(argv))
    from drivers.cli import main

    sys.exit(main(argv))


class ForkedChild:
    """`snorkel-hil ARGV` in a fork of this process, with the part of ``subprocess.Popen`` the bus
    run uses: ``pid``, ``returncode``, ``poll``, ``wait``, ``terminate``, ``kill``
    (``returncode`` is -N when signal N ended it, as Popen's)."""

    def __init__(self, argv: list[str], stderr_path: Path) -> None:
        if threading.active_count() != 1:
            raise SnorkelError(
                f"fork launch from a process with {threading.active_count()} threads "
                "(a fork keeps only the calling thread): exec the children instead"
            )
        self.args = argv
        self._proc = multiprocessing.get_context("fork").Process(
            target=_child_main, args=(list(argv), str(stderr_path)), name=f"snorkel-hil {argv[0]}"
        )
        self._proc.start()
        self.pid: int = self._proc.pid  # type: ignore[assignment]

    @property
    def returncode(self) -> int | None:
        return self._proc.exitcode

    def poll(self) -> int | None:
        return self._proc.exitcode

    def wait(self, timeout: float | None = None) -> int:
        self._proc.join(timeout)
        if self._proc.exitcode is None:
            raise subprocess.TimeoutExpired(f"snorkel-hil {' '.join(self.args)}", timeout or 0.0)
        return self._proc.exitcode

    def terminate(self) -> None:
        self._proc.terminate()

    def kill(self) -> None:
        self._proc.kill()
