"""Read, check, recover, merge and export MCAP logs written by :mod:`drivers.recorder`.

One module per job; this package re-exports their public functions, so callers write
``from drivers import logread; logread.info(path)``:

- :func:`iter_messages`, :func:`info` (read.py): decoded messages in log-time order (mcap's reader
  with the mcap-protobuf-support decoders; schemas come from the file itself); a log's channels,
  message counts, time span, metadata and attachments; :func:`attachments` (their content).
- :func:`iter_lean` (lean.py): the messages of some channels in file order, about 2.5x faster
  (chunks cut with struct), for readers of every frame (replay).
- damage.py: the tolerant record-by-record scan of a damaged file (no footer, a truncated chunk).
- :func:`check` (integrity.py): what a possibly damaged file still holds, never raising on damage.
- :func:`recover` (recovery.py): every readable record rewritten into a new, valid file.
- :func:`merge` (joining.py): two logs of one run (station side + CAN side) in log-time order.
- :func:`export_can` (can_export.py): the ``CanFrame`` channels with python-can's own writers
  (ASC, BLF, canutils .log), so ``python -m can.player`` can replay them.
- records.py: the dataclasses they return; files.py: opening, creating, decoding.

All functions raise :class:`drivers.errors.LogError` with a message that names the file and the
problem for input they cannot use.
"""

from drivers.logread.can_export import CAN_FORMATS, can_message, export_can
from drivers.logread.integrity import check
from drivers.logread.joining import merge
from drivers.logread.lean import iter_lean
from drivers.logread.read import attachment, attachments, info, iter_messages
from drivers.logread.records import ChannelInfo, CheckReport, LogInfo, LogMessage, RecoverResult
from drivers.logread.recovery import recover

__all__ = [
    "LogMessage",
    "ChannelInfo",
    "LogInfo",
    "CheckReport",
    "RecoverResult",
    "iter_messages",
    "iter_lean",
    "info",
    "attachment",
    "attachments",
    "check",
    "recover",
    "merge",
    "export_can",
    "can_message",
    "CAN_FORMATS",
]
