"""What a replay reads from a log: the vehicle's CAN traffic in the order the vehicle saw it, and
the settings the recorded vehicle ran with (read through drivers.logread; no plant, no bus).

Two kinds of log:
- a run log (MCAP, `run --log`, `bench`): its ``can`` channel (every frame the vehicle process
  received, rx, and sent, tx), its ``vehicle_input`` channel (the vehicle loop's own inputs,
  numbered in one sequence with the frames: hil.transport.input_record), the ``run`` / ``scenario``
  / ``truth_profile`` metadata and the config files attached to it;
- a CAN log python-can reads (``.asc``, ``.blf``, candump/canutils ``.log``): frames only, so the
  caller names the scenario (``--scenario``).  Direction comes from the DBC: a frame whose id the
  vehicle node sends is vehicle-to-world, every other one world-to-vehicle.

Every problem with the input is a :class:`~hil.errors.LogError` naming the file and what is wrong.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from drivers import logread
from hil.errors import LogError

CAN_LOG_SUFFIXES = (".asc", ".blf", ".log")


@dataclass(slots=True)
class RecordedFrame:
    """One recorded CAN frame.  A received one is also what the replay's bus (hil.replay.engine.
    LogBus) hands the vehicle's FramePort, which reads the attributes of a python-can Message named
    here: the recorder logs data frames only, so a recorded frame is never a remote, error or FD
    frame.  (Slotted, not frozen: a frozen dataclass costs 1.5 us a frame to build, a replay
    builds some 37 000.)"""

    arbitration_id: int
    data: bytes
    tx: bool  # sent by the vehicle (vehicle-to-world); else received
    is_extended_id: bool = False
    stamp_ns: int = 0
    sequence: int = 0  # the vehicle recorder's number (0: not numbered)
    is_remote_frame: ClassVar[bool] = False
    is_error_frame: ClassVar[bool] = False
    is_fd: ClassVar[bool] = False

    @property
    def timestamp(self) -> float:
        """Receive time (s), as python-can's Message.timestamp."""
        return self.stamp_ns / 1e9


@dataclass
class RecordedLog:
    path: str
    kind: str  # "mcap" | "asc" | "blf" | "log"
    frames: list[RecordedFrame]
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    ordered_by: str = "file"  # "sequence" | "log time" | "file"
    modes: list[str] = field(default_factory=list)  # the recorded mode channel, one per message
    gaps: list[tuple[int, int]] = field(default_factory=list)  # (sequence before the gap, records missing)
    inputs: list[tuple[int, Any]] = field(default_factory=list)  # (sequence, snorkel.VehicleInput), in order

    @property
    def run(self) -> dict[str, str]:
        return self.metadata.get("run", {})

    @property
    def transport(self) -> str:
        return self.run.get("transport", "unknown (a CAN log)" if self.kind != "mcap" else "unknown")


def read_log(path: str | os.PathLike[str], vehicle_ids: frozenset[int] = frozenset()) -> RecordedLog:
    """The recorded log at ``path``; ``vehicle_ids``: the frame ids the vehicle sends (DBC), used to
    tell direction in CAN logs that carry none."""
    p = Path(path)
    if p.is_dir():
        raise LogError(f"{p}: is a folder, expected a log file (.mcap, .asc, .blf or candump .log)")
    if not p.exists():
        raise LogError(f"{p}: no such file")
    if p.suffix.lower() in CAN_LOG_SUFFIXES:
        return _read_can_log(p, vehicle_ids)
    return _read_mcap(p)


def _read_mcap(p: Path) -> RecordedLog:
    inf = logread.info(p)  # LogError: not MCAP, empty, damaged summary
    if not inf.complete:
        raise LogError(
            f"{p}: truncated or damaged log (no footer/summary); `snorkel-hil log recover {p}` writes "
            "what is readable into a new file, which replay then reads up to where it ends"
        )
    can_topics = [c.topic for c in inf.channels if c.schema_name.rsplit(".", 1)[-1] == "CanFrame"]
    if not can_topics:
        chans = ", ".join(f"{c.topic} [{c.schema_name}]" for c in inf.channels) or "none"
        raise LogError(
            f"{p}: no CanFrame channel, so nothing to replay (channels: {chans}); is this a snorkel-hil run log?"
        )
    if len(can_topics) > 1:
        raise LogError(
            f"{p}: {len(can_topics)} CanFrame channels ({', '.join(can_topics)}); expected one (the vehicle's)"
        )
    mode_topics = [c.topic for c in inf.channels if c.schema_name.rsplit(".", 1)[-1] == "Mode"]
    input_topics = [c.topic for c in inf.channels if c.schema_name == "snorkel.VehicleInput"]
    frames: list[tuple[int, int, RecordedFrame]] = []
    modes: list[str] = []
    inputs: list[tuple[int, Any]] = []
    n = 0
    can_topic = can_topics[0]
    try:
        for m in logread.iter_lean(p, can_topics + mode_topics + input_topics):  # file order; sorted below
            f = m.message
            if m.topic != can_topic:
                if m.topic in mode_topics:
                    modes.append(f.mode)
                else:
                    inputs.append((m.sequence, f))
                continue
            direction = f.direction
            if direction != "rx" and direction != "tx":
                raise LogError(f"{p}: CAN frame {n} has direction {direction!r}; expected 'rx' or 'tx'")
            # the CanFrame fields are int, bytes and bool already (protobuf's types)
            frame = RecordedFrame(f.arbitration_id, f.data, direction == "tx", f.is_extended_id, f.stamp_ns, m.sequence)
            frames.append((m.sequence or m.log_time_ns, n, frame))
            n += 1
    except (AttributeError, TypeError) as err:
        raise LogError(f"{p}: channel {can_topics[0]!r} does not hold snorkel CanFrame messages ({err})") from err
    numbered = bool(frames) and frames[0][0] < 1 << 40  # a sequence, not a log time in ns
    frames.sort(key=lambda x: (x[0], x[1]))  # stable: file order among equal log times
    ordered_by = "sequence" if numbered else "log time"  # the vehicle's recorder numbers its frames
    inputs.sort(key=lambda x: x[0])
    gaps: list[tuple[int, int]] = []
    if ordered_by == "sequence":  # frames and input records share the vehicle recorder's numbers
        gaps = sequence_gaps(sorted([s for s, _, _ in frames] + [s for s, _ in inputs]))
    return RecordedLog(
        str(p),
        "mcap",
        [f for _, _, f in frames],
        inf.metadata,
        logread.attachments(p),
        ordered_by,
        modes,
        gaps,
        inputs if ordered_by == "sequence" else [],
    )


def sequence_gaps(seqs: list[int]) -> list[tuple[int, int]]:
    """Where a numbered record (1, 2, 3, ...) has holes: (last sequence before, how many missing).
    The vehicle's recorder numbers a frame even when its queue drops it, so a drop shows here."""
    out = []
    prev = 0
    for s in seqs:
        if s > prev + 1:
            out.append((prev, s - prev - 1))
        prev = max(prev, s)
    return out


def _read_can_log(p: Path, vehicle_ids: frozenset[int]) -> RecordedLog:
    import can

    kind = p.suffix.lower()[1:]
    frames: list[RecordedFrame] = []
    try:
        reader = can.LogReader(str(p))
        for i, msg in enumerate(reader):
            if msg.is_error_frame:
                continue
            if not isinstance(msg.arbitration_id, int) or msg.dlc < 0:
                raise LogError(f"{p}: frame {i} is malformed")
            frames.append(
                RecordedFrame(
                    int(msg.arbitration_id),
                    bytes(msg.data),
                    msg.arbitration_id in vehicle_ids and not msg.is_extended_id,
                    bool(msg.is_extended_id),
                    round((msg.timestamp or 0.0) * 1e9),
                )
            )
    except LogError:
        raise
    except Exception as err:  # noqa: BLE001 - python-can's readers raise many kinds on a damaged file
        raise LogError(f"{p}: not a readable {kind} CAN log ({type(err).__name__}: {err})") from err
    if not frames:
        raise LogError(f"{p}: no CAN frames in this {kind} log")
    return RecordedLog(str(p), kind, frames)


def recorded_controllers(log: RecordedLog) -> dict[str, str] | None:
    text = log.run.get("controllers")
    if text is None:
        return None
    try:
        out = json.loads(text)
    except json.JSONDecodeError as err:
        raise LogError(f"{log.path}: metadata run.controllers is not JSON ({err})") from err
    if not isinstance(out, dict):
        raise LogError(f"{log.path}: metadata run.controllers is {out!r}; expected a DOF -> controller map")
    return {str(k): str(v) for k, v in out.items()}
