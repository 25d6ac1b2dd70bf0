"""The Zenoh link between vehicle and station: config, keys, commands, presence, security.

See docs/link.md.  Import the submodules directly (``from drivers.link.commands
import CommandServer``); this package imports nothing heavy itself.
"""
