"""Which addresses a bench process may listen on: loopback only, unless the operator says
``--allow-lan`` (README "Network exposure").

Without ``allow_lan`` a listener bound to a wildcard (``0.0.0.0``, ``::``) or to any
non-loopback address would let another machine reach the vehicle's link or the tether, and
would send telemetry off this machine; both are refused here, before any socket is opened.
"""

from __future__ import annotations

import ipaddress

from drivers.errors import ConfigError

#: Host spellings that mean "every interface".
WILDCARDS = frozenset({"", "0.0.0.0", "::", "[::]", "*"})
#: Host names that are loopback by definition (RFC 6761); other names are refused, since what
#: they resolve to can change under us.
LOOPBACK_NAMES = frozenset({"localhost"})


def is_wildcard(host: str) -> bool:
    return host.strip() in WILDCARDS


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 (bracketed or not) and ``localhost``."""
    h = host.strip().strip("[]").split("%")[0]
    if h.lower() in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(h).is_loopback
    except ValueError:
        return False


def check_listen_host(host: str, what: str, allow_lan: bool) -> None:
    """Refuse a wildcard or non-loopback ``host`` for the listener ``what`` unless ``allow_lan``."""
    if allow_lan:
        return
    if is_wildcard(host):
        raise ConfigError(
            f"{what}: expected a loopback address (127.0.0.1, ::1, localhost), but got the wildcard "
            f"{host or '(empty)'!r}, which listens on every interface: pass --allow-lan if that is what you want"
        )
    if not is_loopback(host):
        raise ConfigError(
            f"{what}: expected a loopback address (127.0.0.1, ::1, localhost), but got {host!r}; "
            f"listening on another interface lets other machines in and sends the link off this "
            f"machine: pass --allow-lan if that is what you want"
        )
