"""The DBC read into plain data (the part of it the codec uses), cached by the DBC's own hash.

The DBC stays the single source of every id, rate and scale: this module only remembers what
cantools read from it. Parsing the Snorkel DBC with cantools costs ~15 ms plus ~0.1 s of imports
(cantools, textparser) in every process that builds a codec, the world and the vehicle of a
lockstep run included. So the first parse of a DBC writes its description as JSON to
``__pycache__/<dbc name>.json`` next to it, keyed by the SHA-256 of the DBC's bytes (and the
format below); every later process reads it back and builds the same codec without cantools.
A DBC edited in any byte has another hash, so it is parsed again and the file rewritten. Where
that directory cannot be written, every construction parses the DBC (same result, slower).

``tests/test_can_codec.py`` checks that the cached description equals a fresh cantools parse
and that a changed DBC is parsed again, not served from the cache.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from drivers.errors import ConfigError

#: bump when the description's shape changes: an older cache file is then parsed again
FORMAT = 1

Description = dict[str, Any]


def _value(attrs: dict[str, Any], name: str) -> Any:
    return attrs[name].value if name in attrs else None


def describe(db: Any) -> Description:
    """The codec's view of a cantools Database: database and node attributes, messages, signals."""
    attrs = db.dbc.attributes if db.dbc else {}
    nodes = []
    for node in db.nodes:
        na = node.dbc.attributes if node.dbc else {}
        nodes.append(
            {"name": node.name, "NodeId": _value(na, "NodeId"), "HeartbeatPeriodMs": _value(na, "HeartbeatPeriodMs")}
        )
    messages = []
    for m in db.messages:
        signals = []
        for s in m.signals:
            c = s.conversion
            signals.append(
                {
                    "name": s.name,
                    "start": s.start,
                    "length": s.length,
                    "byte_order": s.byte_order,
                    "is_signed": s.is_signed,
                    "is_float": s.is_float,
                    "is_multiplexer": s.is_multiplexer,
                    "multiplexer_ids": list(s.multiplexer_ids) if s.multiplexer_ids else None,
                    "minimum": s.minimum,
                    "maximum": s.maximum,
                    "scale": c.scale,
                    "offset": c.offset,
                    "choices": [[int(k), str(v)] for k, v in c.choices.items()] if c.choices else None,
                }
            )
        messages.append(
            {
                "name": m.name,
                "frame_id": m.frame_id,
                "length": m.length,
                "senders": list(m.senders),
                "cycle_time": m.cycle_time,
                "is_extended_frame": m.is_extended_frame,
                "is_fd": m.is_fd,
                "signals": signals,
            }
        )
    return {
        "Baudrate": _value(attrs, "Baudrate"),
        "SnorkelUdpGroup": _value(attrs, "SnorkelUdpGroup"),
        "nodes": nodes,
        "messages": messages,
    }


def parse(path: Path) -> Description:
    """Parse ``path`` with cantools (strict) and describe it; ConfigError naming the file otherwise."""
    import cantools

    try:
        db = cantools.database.load_file(str(path), strict=True)
    except FileNotFoundError as err:
        raise ConfigError(f"{path}: CAN database not found") from err
    except Exception as err:  # cantools raises several parse error types
        raise ConfigError(f"{path}: could not parse CAN database: {err}") from err
    if not isinstance(db, cantools.database.can.Database):
        raise ConfigError(f"{path}: expected a CAN database (DBC), but got a {type(db).__name__}")
    return describe(db)


def cache_path(path: Path) -> Path:
    """Where the description of the DBC at ``path`` is kept."""
    return path.parent / "__pycache__" / f"{path.name}.json"


def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError as err:
        raise ConfigError(f"{path}: CAN database not found") from err
    except OSError as err:
        raise ConfigError(f"{path}: cannot read the CAN database: {err}") from err


def digest(path: Path) -> str:
    """SHA-256 (hex) of the DBC's bytes: what its description is keyed by."""
    return hashlib.sha256(_read(path)).hexdigest()


def load(path: Path) -> Description:
    """The description of the DBC at ``path``: from its cache when the DBC's hash matches, else parsed
    (and the cache written)."""
    key = hashlib.sha256(_read(path)).hexdigest()
    cache = cache_path(path)
    try:
        stored = json.loads(cache.read_text())
        if stored.get("format") == FORMAT and stored.get("dbc_sha256") == key:
            return stored["description"]
    except (OSError, ValueError, AttributeError):
        pass  # no cache yet, or not one of ours: parse
    desc = parse(path)
    _write(cache, {"format": FORMAT, "dbc_sha256": key, "description": desc})
    return desc


def _write(cache: Path, content: dict[str, Any]) -> None:
    """Write atomically (two processes starting at once each write a whole file or none)."""
    try:
        cache.parent.mkdir(exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=cache.parent, prefix=cache.name, suffix=".tmp")
    except OSError:
        return  # a read-only install: every process parses the DBC (module docstring)
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(content, f)
        os.replace(tmp, cache)
    except OSError:
        Path(tmp).unlink(missing_ok=True)
