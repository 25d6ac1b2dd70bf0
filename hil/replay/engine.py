"""Replay: the vehicle's own loop (hil.transport.vehicle_loop.run_vehicle, the object and code the
bench runs) fed from a recorded log instead of a bus, and every frame it sends compared, byte for
byte, with the frame the recorded vehicle sent at that place.

The bus handle is :class:`LogBus`: ``recv`` hands out the recorded world-to-vehicle frames (sensor
data, thruster status, heartbeats, SYNC) in the recorded order, ``send_frame`` keeps what the
vehicle sends.  So the step trigger (SYNC + the frames it announces), strict decoding and bad-frame
counting, the node-health clock and the controllers are the bench's own; only the bus is missing.

A run log with the vehicle's input record (its ``vehicle_input`` channel, any transport) replays
from that record (hil.replay.recorded_inputs): the steps, clocks, stalls and commands the recorded
loop had, so real-time logs replay exactly too.  Without one (older logs, CAN logs) the bench's
loop runs on the SYNC trigger, which is exact for lockstep logs: every input the vehicle used (the
frames, their order, the SYNC that triggers each step, the clock k * period) is in the CAN record.
The boot heartbeats the vehicle sends before the first SYNC are timed by the wall clock (one each
50 ms until the world starts): each recorded one is compared with the heartbeat the replayed
vehicle sends at boot, their number is not.
"""

from __future__ import annotations

import contextlib
import json
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from drivers.can_codec import CanCodec, FrameError
from hil.config import CONFIG_DIR, ConfigError
from hil.errors import LogError, UsageError
from hil.replay.recorded_inputs import RESYNC, run_from_inputs
from hil.replay.recorded_inputs import STEPS as STEP_KINDS
from hil.replay.settings import ReplaySettings, apply_set, parse_set, settings_for
from hil.replay.source import RecordedFrame, RecordedLog, read_log
from hil.runner import parse_controllers
from hil.telemetry import vehicle_messages
from hil.transport.frames import FramePort
from hil.transport.vehicle_loop import run_vehicle


class LogBus:
    """A bus handle (the part of drivers.bus.BusHandle the vehicle loop uses) backed by a log."""

    transport = "replay"

    def __init__(self, frames: list[RecordedFrame], sync_id: int, heartbeat_id: int) -> None:
        self._rx = [f for f in frames if not f.tx]  # each read by FramePort as a python-can Message
        self._i = 0
        self._sync_id = sync_id
        self._hb_id = heartbeat_id
        self.synced = False  # the first SYNC has been handed out (the vehicle left boot)
        self.heartbeats = 0  # vehicle heartbeats sent after boot (one ends each step)
        self.sent: list[tuple[int, int, bytes, bool]] = []  # (step, id, data, after boot)
        self.reopened = 0

    @property
    def exhausted(self) -> bool:
        return self._i >= len(self._rx)

    @property
    def delivered(self) -> int:
        return self._i

    def recv(self, timeout: float | None = None) -> RecordedFrame | None:
        if self._i >= len(self._rx):
            return None
        m = self._rx[self._i]
        self._i += 1
        if m.arbitration_id == self._sync_id and not m.is_extended_id:
            self.synced = True
        return m

    def send_frame(self, frame_id: int, data: bytes, *_a: Any, **_kw: Any) -> None:
        self.sent.append((self.heartbeats, frame_id, bytes(data), self.synced))
        if self.synced and frame_id == self._hb_id:
            self.heartbeats += 1

    def reopen(self) -> None:
        self.reopened += 1

    def stats(self) -> dict[str, int]:
        return {"frames_delivered": self._i, "frames_sent": len(self.sent)}


class _Watch:
    """What run_vehicle's ``link`` hook sees of a replay: the vehicle object and, if asked, every
    step's control and thrusters telemetry (hil.telemetry.vehicle_messages, the builder the logs
    use) for --out.  Unlike the Zenoh link it changes nothing on the vehicle."""

    def __init__(self, keep: bool, scenario: str) -> None:
        self.lock = contextlib.nullcontext()
        self.vehicle: Any = None
        self.keep = keep
        self.scenario = scenario
        self.telemetry: list[dict[str, Any]] = []  # per step: kind -> message

    def attach(self, vehicle: Any) -> None:
        self.vehicle = vehicle

    def take_applied(self) -> list[Any]:
        return []  # a replay applies nothing from a link (recorded changes: hil.replay.recorded_inputs)

    def on_step(self, k: int, out: Any, n_steps: int, sim_time_s: float) -> None:
        if self.keep:
            msgs = vehicle_messages(self.vehicle, out, k, n_steps, sim_time_s, 0, self.scenario)
            self.telemetry.append({kind: m for kind, m in msgs if kind in ("control", "thrusters")})


@dataclass
class Divergence:
    step: int
    t_s: float
    can_id: int
    message: str
    signal: str | None
    recorded: Any
    replayed: Any

    def to_json(self) -> dict[str, Any]:
        return {
            "step": self.step,
            "t_s": self.t_s,
            "can_id": self.can_id,
            "message": self.message,
            "signal": self.signal,
            "recorded": self.recorded,
            "replayed": self.replayed,
        }


@dataclass
class ReplayResult:
    log: str
    transport: str
    steps: int
    recorded_steps: int
    frames_compared: int
    frames_recorded_tx: int
    frames_replayed_tx: int
    mismatches: int
    first_divergence: Divergence | None
    wall_s: float
    sim_s: float
    exact_claimed: bool  # the log holds every input the vehicle used (an input record, or lockstep)
    what_if: list[str]
    notes: list[str] = field(default_factory=list)
    bad_frames: dict[str, int] = field(default_factory=dict)
    record: Any = None  # the replayed RunRecord (control half)
    telemetry: list[dict[str, Any]] = field(default_factory=list)  # replayed control/thrusters per step
    recorded_setpoints: list[tuple[float, ...]] = field(default_factory=list)
    vehicle: Any = None
    log_kind: str = "mcap"
    expected_steps: int = 0  # the steps the recorded run made (run_end), else was asked for
    gaps: int = 0  # holes in the numbered record (CAN frames and input records)
    driven_by: str = "sync"  # "input record" (the vehicle's own) | "sync" (the SYNC trigger)
    gaps_at: list[dict[str, int]] = field(default_factory=list)  # gap_places
    input_record: dict[str, int] = field(default_factory=dict)  # what the input record held (counts)
    unfit: list[str] = field(default_factory=list)  # the record does not fit what the vehicle saw: why

    @property
    def realtime_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("inf")

    @property
    def complete_match(self) -> bool:
        """Every recorded step replayed and every frame the vehicle sent equal."""
        return (
            self.mismatches == 0
            and self.steps == self.recorded_steps == self.expected_steps
            and self.frames_compared == self.frames_recorded_tx
        )

    @property
    def verdict(self) -> str:
        """exact (a log holding every input: an input record, or lockstep; all equal) | matched (all equal on
        a log that does not hold every input: a CAN log, an older real-time log; consistent, not proven) |
        what-if | not exact"""
        if self.what_if:
            return "what-if"
        if self.exact:
            return "exact"
        return "matched" if self.complete_match and not self.gaps and not self.unfit else "not exact"

    @property
    def exact(self) -> bool:
        """Replayed every recorded step and every frame matched, on a log that holds every input."""
        return self.exact_claimed and not self.what_if and self.complete_match

    def to_json(self) -> dict[str, Any]:
        return {
            "log": self.log,
            "steps": self.steps,
            "frames_compared": self.frames_compared,
            "mismatches": self.mismatches,
            "first_divergence": None if self.first_divergence is None else self.first_divergence.to_json(),
            "wall_s": self.wall_s,
            "realtime_factor": self.realtime_factor,
            "transport": self.transport,
            "recorded_steps": self.recorded_steps,
            "expected_steps": self.expected_steps,
            "frames_recorded_tx": self.frames_recorded_tx,
            "frames_replayed_tx": self.frames_replayed_tx,
            "exact": self.exact,
            "verdict": self.verdict,
            "open_loop": bool(self.what_if),
            "what_if": self.what_if,
            "bad_frames": self.bad_frames,
            "notes": self.notes,
            "driven_by": self.driven_by,
            "gaps": self.gaps_at,
            "input_record": self.input_record,
        }


def _tag_recorded(frames: list[RecordedFrame], sync_id: int, hb_id: int) -> list[tuple[int, int, bytes, bool]]:
    """Recorded vehicle-to-world frames as (step, id, data, after boot), tagged like LogBus.sent."""
    out = []
    synced, beats = False, 0
    for f in frames:
        if not f.tx:
            if f.arbitration_id == sync_id and not f.is_extended_id:
                synced = True
            continue
        out.append((beats, f.arbitration_id, f.data, synced))
        if synced and f.arbitration_id == hb_id:
            beats += 1
    return out


def _describe(codec: CanCodec, fid: int, rec: bytes | None, rep: bytes | None) -> tuple[str, str | None, Any, Any]:
    """Message name, first differing signal and the two values (decoded when both decode)."""
    try:
        name = codec.message_name(fid)
    except Exception:  # noqa: BLE001 - an id the DBC does not know
        name = f"unknown id {fid:#x}"
    if rec is None or rep is None:
        return name, None, None if rec is None else rec.hex(), None if rep is None else rep.hex()
    try:
        _, a = codec.decode(fid, rec)
        _, b = codec.decode(fid, rep)
    except FrameError:
        return name, None, rec.hex(), rep.hex()
    for k in a:
        if a[k] != b.get(k):
            return name, k, a[k], b.get(k)
    return name, None, rec.hex(), rep.hex()


def compare(
    recorded: list[tuple[int, int, bytes, bool]],
    replayed: list[tuple[int, int, bytes, bool]],
    codec: CanCodec,
    period_s: float,
    record_cut: bool = False,
) -> tuple[int, int, Divergence | None]:
    """(frames compared, mismatches, first divergence) of the vehicle-to-world frames.
    ``record_cut``: the record ends before the run did (a recovered log): what the replay sent after
    its last recorded frame has nothing to be compared with, and is no mismatch."""
    mismatches = compared = 0
    first: Divergence | None = None

    def note(step: int, fid: int, a: bytes | None, b: bytes | None) -> None:
        nonlocal first
        if first is None:
            name, sig, ra, rb = _describe(codec, fid, a, b)
            first = Divergence(step, round(step * period_s, 9), fid, name, sig, ra, rb)

    boot_rec = [r for r in recorded if not r[3]]
    boot_rep = [r for r in replayed if not r[3]]
    run_rec = [r for r in recorded if r[3]]
    run_rep = [r for r in replayed if r[3]]
    boot_frames = {(fid, data) for _, fid, data, _ in boot_rep}
    for _, fid, data, _ in boot_rec:  # boot: timed by the wall clock, each compared with the replayed boot frame
        compared += 1
        if (fid, data) not in boot_frames:
            mismatches += 1
            ref = boot_rep[0] if boot_rep else None
            note(0, fid, data, None if ref is None else ref[2])
    for i in range(len(run_rec) if record_cut else max(len(run_rec), len(run_rep))):
        a = run_rec[i] if i < len(run_rec) else None
        b = run_rep[i] if i < len(run_rep) else None
        if a is not None:
            compared += b is not None
        if a is not None and b is not None and a[1] == b[1] and a[2] == b[2]:
            continue
        mismatches += 1
        step = (a or b)[0]
        fid = (a or b)[1]
        if a is not None and b is not None and a[1] != b[1]:
            note(step, a[1], a[2], None)
        else:
            note(step, fid, None if a is None else a[2], None if b is None else b[2])
    return compared, mismatches, first


def _recorded_setpoints(tagged: list[tuple[int, int, bytes, bool]], codec: CanCodec) -> list[tuple[float, ...]]:
    ids = [codec.frame_id(f"THR_SETPOINT_{n}") for n in ("PORT", "STBD", "VFWD", "VAFT")]
    steps: dict[int, list[float]] = {}
    for step, fid, data, after in tagged:
        if after and fid in ids:
            steps.setdefault(step, [0.0] * 4)[ids.index(fid)] = codec.decode(fid, data)[1]["thrust_setpoint_N"]
    return [tuple(steps[k]) for k in sorted(steps)]


def gap_places(log: RecordedLog) -> list[dict[str, int]]:
    """Each hole of the numbered record: after which sequence, how many records, and (with an input
    record) the control step it fell in (the step after the last step record before it)."""
    from bisect import bisect_left

    marks = [(seq, x.step) for seq, x in log.inputs if x.kind in STEP_KINDS]
    seqs = [m[0] for m in marks]
    out = []
    for after, missing in log.gaps:
        g = {"after_sequence": after, "missing": missing}
        if marks:
            i = bisect_left(seqs, after + 1)
            g["step"] = marks[i - 1][1] + 1 if i > 0 else 0
        out.append(g)
    return out


def replay(
    log: RecordedLog, settings: ReplaySettings, codec: CanCodec | None = None, keep_outputs: bool = False
) -> ReplayResult:
    """Run the vehicle software on the log's inputs and compare what it sends (see the module doc)."""
    codec = codec or CanCodec()
    bench = settings.bench
    period = bench.ctrl.control_period_s
    sync_id, hb_id = codec.frame_id("SYNC"), codec.frame_id("HEARTBEAT_VEHICLE")
    notes = list(settings.notes)
    transport = log.transport
    has_record = bool(log.inputs)
    exact_claimed = has_record or transport.startswith("lockstep")
    if not any(f.arbitration_id == sync_id and not f.tx for f in log.frames):
        what = "an in-process run (`run --log` without --transport)" if transport == "inproc" else "this log"
        raise_log = f"{log.path}: {what} has no SYNC frame, so no control step can be triggered from it"
        raise LogError(raise_log + "; replay reads bus logs: record with `run --transport lockstep --log`")
    if has_record:
        pass  # what the record held is said below, after the replay
    elif transport.startswith("realtime"):
        notes.append(
            "real-time log: the vehicle's wall-clock inputs (timer steps, node ages, stall drops, "
            "link commands) are not in the CAN record, so this replay steps on SYNC and the lockstep "
            "clock: equal frames are consistent with the log, not proof (docs/replay.md)"
        )
    elif log.kind != "mcap":
        notes.append(
            f"a .{log.kind} CAN log carries no input record and no transport: a replay that matches "
            "every frame is consistent with it, exact replay is claimed only for lockstep run logs"
        )
    elif not exact_claimed:
        notes.append(f"transport {transport}: exact replay is claimed only for lockstep logs")
    if log.kind == "mcap" and log.ordered_by != "sequence":
        notes.append("frames ordered by log time (this log's recorder did not number its frames)")
    if log.gaps:
        gaps_at = gap_places(log)
        where = ", ".join(
            f"{g['missing']} after sequence {g['after_sequence']}" + (f" (in step {g['step']})" if "step" in g else "")
            for g in gaps_at[:5]
        ) + (" ..." if len(gaps_at) > 5 else "")
        what = "CAN frames and input records" if has_record else "CAN frames"
        notes.append(
            f"the numbered record ({what}) has {len(log.gaps)} gaps ({sum(n for _, n in log.gaps)} records "
            f"missing: {where}; recorder queue drops): not exact"
        )
        exact_claimed = False
    if not has_record and any(m != "armed" for m in log.modes):
        first = next(i for i, m in enumerate(log.modes) if m != "armed")
        notes.append(
            f"the recorded vehicle left 'armed' (mode {log.modes[first]!r} at telemetry message {first}): "
            "operator commands and failsafe are not in the CAN record; this replay stays armed"
        )
        exact_claimed = False
    if settings.what_if:
        notes.append(
            "what-if replay, open loop: the inputs are what the recorded vehicle saw, not what this "
            "software would have caused; divergence is the result, not a fault"
        )
    bus = LogBus(log.frames, sync_id, hb_id)
    port = FramePort(bus, codec)
    recorded_tx = _tag_recorded(log.frames, sync_id, hb_id)
    n_steps = (
        settings.n_steps
        if settings.n_steps is not None
        else sum(1 for _, fid, _, after in recorded_tx if after and fid == hb_id)
    )
    watch = _Watch(keep_outputs, bench.scenario.name)
    t0 = time.perf_counter()
    if has_record:
        record, stats = run_from_inputs(bench, port, log.frames, log.inputs, n_steps, watch)
    else:
        record, stats = run_vehicle(bench, port, "lockstep", n_steps, stop=lambda: bus.exhausted, link=watch)
    wall = time.perf_counter() - t0
    if has_record:
        notes.append(
            f"replayed from the vehicle's input record ({len(log.inputs)} records: {stats['sync_steps']} steps on "
            f"SYNC, {stats['timer_steps']} on the vehicle's timer, {stats['stalls']} stalls, {stats['resyncs']} "
            f"resyncs, {stats['late_syncs']} late SYNCs, {stats['applied']} commands and mode changes)"
        )
        if "input_record_error" in stats:
            notes.append(f"the input record does not fit the CAN record: {stats['input_record_error']}: not exact")
            exact_claimed = False
    recorded_steps = sum(1 for _, fid, _, after in recorded_tx if after and fid == hb_id)
    if has_record:  # the steps a resync passed over (no control, no frames) are steps of the run too
        recorded_steps += sum(x.to_step - x.step for _, x in log.inputs if x.kind == RESYNC)
    run_end = log.metadata.get("run_end", {})
    expected = int(run_end["steps"]) if "steps" in run_end else n_steps
    cut = recorded_steps < expected and bus.exhausted
    compared, mismatches, first = compare(recorded_tx, bus.sent, codec, period, record_cut=cut)
    if cut:
        beyond = sum(1 for r in bus.sent if r[3]) - sum(1 for r in recorded_tx if r[3])
        if beyond > 0:
            notes.append(
                f"the record ends inside step {recorded_steps}: the {beyond} frames the replay sent after "
                "its last recorded frame were not compared"
            )
    if log.kind == "mcap" and "run_end" not in log.metadata:
        notes.append("the log has no run_end record (the run did not end cleanly, or this is a recovered log)")
    if stats["steps"] < n_steps:
        notes.append(
            f"the log ends after step {stats['steps'] - 1} of {n_steps} ({bus.delivered} world-to-vehicle frames)"
        )
    bad = {k: v for k, v in port.bad.as_dict().items() if v}
    unfit = []
    if "input_record_error" in stats:
        unfit.append(stats["input_record_error"])
    if has_record and "vehicle_bad_frames" in run_end:
        # frames counted as bad are replayed as the vehicle saw them: through the same FramePort.
        # Datagrams that were no CAN frame at all ("not_can") never reach the record.
        counted = {k: int(v) for k, v in json.loads(run_end["vehicle_bad_frames"]).items() if k != "not_can"}
        replayed = {k: v for k, v in bad.items() if k != "not_can"}
        if counted != replayed and not cut:
            unfit.append(
                f"bad frames: the recorded vehicle counted {counted or 'none'}, this replay {replayed or 'none'}"
            )
            notes.append(unfit[-1] + ": not exact")
            exact_claimed = False
    return ReplayResult(
        log.path,
        transport,
        stats["steps"],
        recorded_steps,
        compared,
        len(recorded_tx),
        len(bus.sent),
        mismatches,
        first,
        wall,
        stats["steps"] * period,
        exact_claimed,
        list(settings.what_if),
        notes,
        bad,
        record,
        watch.telemetry,
        _recorded_setpoints(recorded_tx, codec),
        watch.vehicle,
        log.kind,
        expected,
        len(log.gaps),
        "input record" if has_record else "sync",
        gap_places(log),
        {"records": len(log.inputs), **{k: v for k, v in stats.items() if isinstance(v, int) and k != "steps"}}
        if has_record
        else {},
        unfit,
    )


@contextlib.contextmanager
def _no_cyclic_gc():
    """Python's cyclic garbage collector off for the replay, on again after (and as it was).

    A replay builds some 80 000 small objects that live until it ends (decoded frames, recorded
    frames, the run record): each allocation burst triggers a collection that walks every live
    object, so the collector's passes cost 15-25 % of the replay and grow with whatever else the
    process holds (a perf run, a `replay --check` of many logs). Nothing a replay builds is
    cyclic garbage; reference counting frees it all the same."""
    import gc

    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def replay_one(
    path: str | Path,
    scenario: str | None = None,
    controller: str | None = None,
    sets: list[str] = (),
    out: str | None = None,
) -> ReplayResult:
    """`snorkel-hil replay PATH ...`: read, build the software, replay, compare (and write --out).
    The command line is checked before any file is read; ``wall_s`` includes reading the log."""
    parsed = parse_set(list(sets))  # the command line first: a usage error before any log is read
    if parsed:  # (keys and ranges again on the log's own controllers.toml later)
        current = CONFIG_DIR / "controllers.toml"
        apply_set(tomllib.loads(current.read_text()), parsed, str(current))
    if controller:
        try:
            parse_controllers(controller)
        except ConfigError as err:
            raise UsageError(str(err)) from err
    if out is not None and Path(out).exists() and Path(path).exists() and Path(out).resolve() == Path(path).resolve():
        raise UsageError(f"--out {out}: is the log being replayed; choose another file")
    t0 = time.perf_counter()
    with _no_cyclic_gc():
        codec = CanCodec()
        log = read_log(path, codec.frame_ids_sent_by("vehicle"))
        settings = settings_for(log, scenario, controller, list(sets))
        res = replay(log, settings, codec, keep_outputs=out is not None)
    res.wall_s = time.perf_counter() - t0  # the whole replay: reading the log included
    if out is not None:
        from hil.replay.output import write_replay_mcap

        write_replay_mcap(out, log, res, settings)
    return res
