"""Private network namespaces, so a udp_multicast CAN bus never leaves the machine.

On this kind of host the multicast route goes out through eth0: a python-can
``udp_multicast`` bus opened in the default namespace would put CAN frames on
the LAN.  Every command that opens a udp bus therefore first moves itself (and
the processes it starts, which inherit the namespace) into a network namespace
whose only interface is ``lo`` with ``224.0.0.0/4`` routed to it:

- :func:`enter_private_netns_or_reexec` re-executes the current command under
  ``unshare --net`` (an anonymous namespace, gone when its last process exits);
- :func:`create_named_netns` / :func:`reexec_in_named_netns` use ``ip netns``
  so that several terminals (world, vehicle, candump) can share one namespace.

The state is read from ``/proc/self/net`` (the namespace of this process), not
from ``/sys/class/net``, which shows the namespace sysfs was mounted in.
"""

from __future__ import annotations

import fcntl
import os
import re
import shutil
import socket
import struct
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from drivers.errors import NetnsError

__all__ = [
    "ENV_MARK",
    "interfaces",
    "in_private_netns",
    "multicast_routed_to_lo",
    "private_netns_command",
    "enter_private_netns_or_reexec",
    "create_named_netns",
    "delete_named_netns",
    "named_netns_exists",
    "in_named_netns",
    "reexec_in_named_netns",
    "program_argv",
    "reexec_command",
]

ENV_MARK = "SNORKEL_NETNS"  # "1" under unshare, the name under ip netns
NETNS_DIR = Path("/run/netns")
_SETUP = "ip link set lo up && ip route add 224.0.0.0/4 dev lo"
_IFF_UP = 0x1
_SIOCGIFFLAGS = 0x8913
_NAME_RE = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")


def interfaces() -> list[str]:
    """Network interfaces of this process's namespace (from /proc/self/net/dev)."""
    lines = Path("/proc/self/net/dev").read_text().splitlines()[2:]
    return [line.split(":", 1)[0].strip() for line in lines if ":" in line]


def _is_up(ifname: str) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        req = struct.pack("16sH14s", ifname.encode(), 0, b"")
        flags = struct.unpack("16sH14s", fcntl.ioctl(s.fileno(), _SIOCGIFFLAGS, req))[1]
    return bool(flags & _IFF_UP)


def multicast_routed_to_lo() -> bool:
    """True when this namespace has a route for 224.0.0.0/4 on dev lo (/proc/self/net/route)."""
    for line in Path("/proc/self/net/route").read_text().splitlines()[1:]:
        f = line.split()
        if len(f) >= 8 and f[0] == "lo":
            # addresses are printed as the raw 32-bit word, i.e. network order read in host order
            dest = socket.ntohl(int(f[1], 16))
            mask = socket.ntohl(int(f[7], 16))
            if (dest, mask) == (0xE0000000, 0xF0000000):
                return True
    return False


def in_private_netns() -> bool:
    """True when the only interface here is ``lo``, it is up, and 224.0.0.0/4 goes to it."""
    try:
        ifs = interfaces()
        return ifs == ["lo"] and _is_up("lo") and multicast_routed_to_lo()
    except OSError:
        return False


def program_argv() -> list[str]:
    """How the running program was started, without its arguments: this interpreter
    (``sys.executable``) and whatever stood before ``sys.argv[1:]`` in ``sys.orig_argv`` (a script
    or console-script path, ``-m pkg.mod``, ``-c CODE``, interpreter options).

    Raises:
        NetnsError: ``sys.argv`` was changed, so the program's own part cannot be told apart.
    """
    orig, args = list(sys.orig_argv), sys.argv[1:]
    cut = len(orig) - len(args)
    if cut < 1 or orig[cut:] != args:
        raise NetnsError(
            f"cannot re-execute this program: sys.argv {sys.argv!r} is not the tail of how it was started ({orig!r})"
        )
    return [sys.executable, *orig[1:cut]]


def reexec_command(argv: Sequence[str]) -> list[str]:
    """The command line that runs the program that called this again, with arguments ``argv``."""
    return [*program_argv(), *argv]


def private_netns_command(command: Sequence[str]) -> list[str]:
    """``command`` wrapped to run in a fresh private namespace (lo up, multicast to lo)."""
    return ["unshare", "--net", "--", "sh", "-c", f'{_SETUP} && exec "$@"', "snorkel-netns", *command]


def _require_root_tools(what: str, tools: Sequence[str]) -> None:
    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        raise NetnsError(
            f"cannot {what}: {', '.join(missing)} not found (install util-linux / iproute2), "
            "or use SocketCAN vcan0 (scripts/vcan-up) instead of the udp bus"
        )
    if os.geteuid() != 0:
        raise NetnsError(
            f"cannot {what}: needs root (CAP_SYS_ADMIN); run as root, or create vcan0 with "
            "`sudo scripts/vcan-up` and use --bus vcan"
        )


def enter_private_netns_or_reexec(argv: Sequence[str], command: Sequence[str] | None = None) -> None:
    """Return when already in a private namespace; otherwise replace this process with
    ``command`` (default: this same program with arguments ARGV) run under ``unshare --net``.

    The re-executed process keeps its pid, so signals and ``ps`` see the same
    command; ``SNORKEL_NETNS=1`` marks its environment.

    Raises:
        NetnsError: unshare is impossible here (not root, tool missing, EPERM),
            or the re-executed process still is not in a private namespace.
    """
    if in_private_netns():
        return
    if os.environ.get(ENV_MARK):
        raise NetnsError(
            f"{ENV_MARK}={os.environ[ENV_MARK]} is set but this network namespace is not private "
            f"(interfaces {interfaces()}, 224.0.0.0/4 to lo: {multicast_routed_to_lo()}); "
            "refusing to open a udp bus"
        )
    what = "enter a private network namespace for the udp bus"
    _require_root_tools(what, ("unshare", "ip", "sh"))
    probe = subprocess.run(private_netns_command(["true"]), capture_output=True, text=True, timeout=10)
    if probe.returncode != 0:
        raise NetnsError(
            f"cannot {what}: `unshare --net` failed: {probe.stderr.strip() or probe.returncode}; "
            "use SocketCAN vcan0 (`sudo scripts/vcan-up`, --bus vcan)"
        )
    cmd = private_netns_command(reexec_command(argv) if command is None else command)
    env = dict(os.environ, **{ENV_MARK: "1"})
    sys.stdout.flush()
    sys.stderr.flush()
    os.execvpe(cmd[0], cmd, env)


def _check_name(name: str) -> None:
    if not _NAME_RE.match(name):
        raise NetnsError(f"netns name: expected letters, digits, '.', '_' or '-' (1..64), got {name!r}")


def named_netns_exists(name: str) -> bool:
    _check_name(name)
    return (NETNS_DIR / name).exists()


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)


def create_named_netns(name: str) -> None:
    """Create ``ip netns NAME`` with lo up and 224.0.0.0/4 routed to lo (idempotent)."""
    _check_name(name)
    _require_root_tools(f"create network namespace {name!r}", ("ip",))
    if not named_netns_exists(name):
        r = _ip("netns", "add", name)
        if r.returncode != 0:
            raise NetnsError(f"cannot create network namespace {name!r}: {r.stderr.strip()}")
    for args in (("link", "set", "lo", "up"), ("route", "replace", "224.0.0.0/4", "dev", "lo")):
        r = _ip("-n", name, *args)
        if r.returncode != 0:
            raise NetnsError(f"network namespace {name!r}: `ip {' '.join(args)}` failed: {r.stderr.strip()}")


def delete_named_netns(name: str) -> None:
    """Delete ``ip netns NAME`` (no error when it does not exist)."""
    if not named_netns_exists(name):
        return
    r = _ip("netns", "delete", name)
    if r.returncode != 0:
        raise NetnsError(f"cannot delete network namespace {name!r}: {r.stderr.strip()}")


def in_named_netns(name: str) -> bool:
    """True when this process runs in ``ip netns NAME``."""
    try:
        mine = os.stat("/proc/self/ns/net")
        theirs = os.stat(NETNS_DIR / name)
    except OSError:
        return False
    return (mine.st_dev, mine.st_ino) == (theirs.st_dev, theirs.st_ino)


def reexec_in_named_netns(name: str, argv: Sequence[str], command: Sequence[str] | None = None) -> None:
    """Return when already in ``ip netns NAME``; otherwise create it if needed and replace
    this process with ``command`` (default: this same program with arguments ARGV) under ``ip netns exec``."""
    if in_named_netns(name):
        if not in_private_netns():
            raise NetnsError(
                f"network namespace {name!r} is not private (interfaces {interfaces()}); refusing to open a udp bus"
            )
        return
    if os.environ.get(ENV_MARK) == name:
        raise NetnsError(f"{ENV_MARK}={name} is set but this process is not in network namespace {name!r}")
    create_named_netns(name)
    cmd = ["ip", "netns", "exec", name, *(reexec_command(argv) if command is None else command)]
    env = dict(os.environ, **{ENV_MARK: name})
    sys.stdout.flush()
    sys.stderr.flush()
    os.execvpe(cmd[0], cmd, env)
