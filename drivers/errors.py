"""Exception tree of the ground layer: every error drivers/ raises, one small tree that foreign
errors (OSError, python-can, Zenoh, mcap) are wrapped into with the cause kept (``raise ... from``).

drivers/ imports neither hil nor station, so the tree lives here; ``hil.errors`` re-uses these
classes (same identities, so ``except ConfigError`` catches a bad DBC as well as a bad TOML)
and adds what only the bench raises.  Messages say what was expected and what came.
"""


class SnorkelError(Exception):
    """Base class: every error the user can cause or must act on (one line at the process edge)."""


class UsageError(SnorkelError):
    """The command line is wrong: an option's value, or a name on it that does not resolve (exit 2)."""


class ConfigError(SnorkelError):
    """A config file or option is missing, malformed or out of range; the message names file, key and range."""


class FrameError(SnorkelError):
    """A CAN frame could not be decoded strictly against the DBC."""


class BusError(SnorkelError):
    """A CAN bus could not be opened or used (kind, channel, port, namespace)."""


class NetnsError(SnorkelError):
    """A private network namespace could not be entered, created or deleted."""


class LinkError(SnorkelError):
    """The Zenoh link (or the tether between its two sides) could not be opened or a command failed."""


class LogError(SnorkelError):
    """A log file is missing, unreadable or damaged beyond recovery."""
