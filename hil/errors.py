"""Exception tree shared by the whole bench (style.md #6)."""


class SnorkelError(Exception):
    """Base class: every error the user can cause or must act on."""


class ConfigError(SnorkelError):
    """A config file is missing, malformed or out of range; the message names file, key and range."""


class FrameError(SnorkelError):
    """A CAN frame could not be decoded strictly against the DBC."""


class LockstepTimeout(SnorkelError):
    """The lockstep clock waited longer than its timeout for the other side."""


class LinkError(SnorkelError):
    """The Zenoh link could not be opened or a command failed."""


class LogError(SnorkelError):
    """A log file is missing, unreadable or damaged beyond recovery."""
