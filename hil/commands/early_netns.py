"""Re-execute into the private network namespace *before* a bus command loads anything heavy.

`run`, `bench`, `world`, `vehicle`, `candump` and `perf` open (or start processes that open) a udp
bus, which must live in a private namespace (drivers/netns.py). They used to re-execute themselves
after importing their module (scenario configs, numpy, python-can: ~0.4 s for `run`), then paid it
again in the namespace. `maybe_reexec(cmd, argv)` looks at the raw argv only (no argparse, no
python-can, no configs), decides whether this invocation will need a udp bus, and if so re-executes
right away. Anything it cannot decide cheaply it leaves to the command's own check, which is still
there and raises the clear error when the namespace cannot be entered.
"""

from __future__ import annotations

import os
import socket
import sys
from collections.abc import Sequence

BUS_COMMANDS = ("run", "bench", "world", "vehicle", "node", "candump", "perf", "soak")


def _opt(argv: Sequence[str], name: str) -> str | None:
    """Value of `--name V` or `--name=V` (last one wins), else None."""
    val = None
    for i, a in enumerate(argv):
        if a == name and i + 1 < len(argv):
            val = argv[i + 1]
        elif a.startswith(name + "="):
            val = a.split("=", 1)[1]
    return val


def _vcan(channel: str = "vcan0") -> bool:
    if not hasattr(socket, "AF_CAN"):
        return False
    from drivers import netns

    try:
        return channel in netns.interfaces()
    except OSError:
        return False


def needs_udp_netns(cmd: str, argv: Sequence[str]) -> bool:
    """True when `snorkel-hil CMD ARGV` will open a udp bus (or start processes that do)."""
    if cmd not in BUS_COMMANDS or "-h" in argv or "--help" in argv or "--allow-lan" in argv:
        return False
    if cmd == "run" and (_opt(argv, "--transport") or "inproc") == "inproc":
        return False
    if cmd == "perf" and _opt(argv, "--suite") != "can":
        return False  # other suites (link: veth namespaces) keep their own setup
    if cmd == "candump" and _opt(argv, "--netns"):
        return False  # a named namespace: candump enters it itself
    env = os.environ.get("SNORKEL_BUS") or "auto"
    kind = "auto" if cmd == "perf" else (_opt(argv, "--bus") or (env if cmd == "candump" else "auto"))
    if kind == "auto":
        channel = _opt(argv, "--channel") if cmd in ("world", "vehicle", "node", "candump") else None
        kind = "vcan" if _vcan(channel or "vcan0") else "udp"
    return kind == "udp"


def maybe_reexec(cmd: str, argv: Sequence[str]) -> None:
    """Re-execute `snorkel-hil ARGV` in a private namespace now if it will need one; otherwise return.
    Never raises: when the namespace cannot be entered the command's own check reports it."""
    try:
        if not needs_udp_netns(cmd, argv):
            return
        from drivers import netns

        if netns.in_private_netns() or os.environ.get(netns.ENV_MARK):
            return
        if cmd == "candump":
            print(
                "candump: entering a private network namespace of its own: only processes started in it "
                "are heard (use --netns NAME to share one with the bench)",
                file=sys.stderr,
                flush=True,
            )
        netns.enter_private_netns_or_reexec(list(argv))
    except Exception:  # noqa: BLE001 - fall back to the command's own (reporting) path
        return
