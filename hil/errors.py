"""Exception tree of the bench: drivers' tree (drivers/errors.py) plus what only hil raises.

The shared classes are re-exported, not copied, so one ``except`` catches an error whichever
layer raised it.
"""

from drivers.errors import (
    BusError,
    ConfigError,
    FrameError,
    LinkError,
    LogError,
    NetnsError,
    SnorkelError,
    UsageError,
)

__all__ = [
    "SnorkelError",
    "UsageError",
    "ConfigError",
    "FrameError",
    "BusError",
    "NetnsError",
    "LinkError",
    "LogError",
    "LockstepTimeout",
]


class LockstepTimeout(SnorkelError):
    """The lockstep clock waited longer than its timeout for the other side."""
