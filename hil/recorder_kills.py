"""Recorder kill campaign (issue 14): SIGKILL the processes that write a run's log, at random moments
of real runs, and check what `log recover` makes of what they left.

    snorkel-hil crash recorder [--kills N] [--seed S] [--window-s W] [--targets recorder,vehicle] [--json]

Each kill is one real-time bench run (hil.bench_run.RecordedBusRun, what `bench --headless` runs:
tether, `snorkel-hil record`, world and vehicle as processes, TLS link with secrets made for the
campaign, udp bus in a private network namespace) on a scenario longer than the window.  A seeded
random moment in ``[0, window_s]`` after the run's witness (below) first saw it (its first telemetry
message, its first CAN frame), one process that holds a log writer gets SIGKILL:

- ``recorder``: `snorkel-hil record`, the station's recorder, which writes the run's log;
- ``vehicle``: the vehicle process, whose CAN tap (hil.run_log.CanTap) writes ``<stem>.can.mcap``.

(The station TUI's command log ``<stem>.station.mcap`` exists only with a TUI, not in these runs.)
The rest of the run is then stopped as the bench stops it, and the damaged file is put through the
real command line, in this process (hil.damaged_logs.run_reader): `log recover`, then `log check`
on the recovered file, which must pass.  From the recovered file:

- **loss**, the recorder's log: a witness session (:class:`Witness`, a second station session
  through the tether, opened when the world starts) notes when each telemetry message arrived;
  every one that arrived more than ``MAX_LOSS_S`` before the kill must be in the recovered file
  (same topic and publish time), and the loss is the age at the kill of the oldest one it lacks
  (0 when it lacks none).  The CAN log: a listener on the bus (:class:`BusWitness`, open before
  world and vehicle open theirs) notes when each frame came; the tap numbers its frames as it takes
  them, so a recovered 1..n is the bus's first n frames, and the loss is the age at the kill of the
  bus's (n+1)-th (0 when the file holds every frame that came before the kill);
- **newest**: kill time - the newest message's log time in the recovered file (both this
  machine's wall clock; log time = when the writer received the message), reported for both;
- **no hole**: the vehicle's control steps (``Control.step``, one per control period) contiguous
  from the first recorded one in the recorder's log; the CAN tap's MCAP sequence numbers (CAN frames and
  the vehicle's input records share one numbering) contiguous from 1 in the CAN log.

A kill counts only when its target was running at the kill and the witness had seen the run;
after each run no process it started may be left (checked in /proc).  Exit 0 only if every kill
held.  ``tests/test_crash_recorder.py`` runs a short campaign; docs/reliability.md the 100-kill one.
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

TARGETS = ("recorder", "vehicle")
#: The issue's bound: a recovered log holds every message up to this long before the kill.
MAX_LOSS_S = 1.0
#: How long a run may take to reach its witness (s) before the kill is given up as not made.
WITNESS_WAIT_S = 20.0
# the CAN tap numbers its CAN frames and the vehicle's input records (docs/replay.md) in one sequence
_TAP_NUMBERED = ("snorkel.CanFrame", "snorkel.VehicleInput")


@dataclass
class Kill:
    index: int
    target: str
    after_s: float  # the kill's moment after the witness first saw the run
    file: str = ""  # the damaged file (removed unless kept)
    vehicle_id: str = ""  # the run's link vehicle id (its processes carry it on their command lines)
    recovered: bool = False  # `log recover` exit 0 and the recovered file passes `log check`
    messages: int = 0  # in the recovered file
    loss_s: float | None = None  # how long before the kill the oldest message the recovered file lacks came
    newest_s: float | None = None  # kill time - the newest message's log time in the recovered file
    witnessed: int = 0  # telemetry messages the witness session / CAN frames the bus witness got before the kill
    missing: int = 0  # of those, not in the recovered file
    first: int | None = None  # first control step / CAN sequence number in the recovered file
    last: int | None = None
    hole: str = ""  # a gap in the control steps / CAN sequence numbers ("" = none)
    orphans: list[str] = field(default_factory=list)  # processes of the run still alive after it
    verdict: str = ""  # "held" or why not

    @property
    def held(self) -> bool:
        return self.verdict == "held"


@dataclass
class Report:
    kills: list[Kill]
    seed: int
    window_s: float
    scenario: str
    load_before: tuple[float, float, float]
    load_after: tuple[float, float, float] = (0.0, 0.0, 0.0)
    wall_s: float = 0.0
    skipped: list[str] = field(default_factory=list)  # runs that could not be killed (why)

    @property
    def ok(self) -> bool:
        return bool(self.kills) and all(k.held for k in self.kills)

    def to_json(self) -> dict[str, Any]:
        losses = [k.loss_s for k in self.kills if k.loss_s is not None]
        newest = [k.newest_s for k in self.kills if k.newest_s is not None]
        per = {t: sum(1 for k in self.kills if k.target == t) for t in TARGETS}
        worst = max(self.kills, key=lambda k: -1.0 if k.loss_s is None else k.loss_s, default=None)
        return {
            "kills": len(self.kills),
            "held": sum(k.held for k in self.kills),
            "per_target": per,
            "worst_loss_s": max(losses) if losses else None,
            "worst": None if worst is None else asdict(worst),
            "mean_loss_s": sum(losses) / len(losses) if losses else None,
            "worst_newest_s": max(newest) if newest else None,
            "witnessed": sum(k.witnessed for k in self.kills),
            "missing": sum(k.missing for k in self.kills),
            "max_loss_bound_s": MAX_LOSS_S,
            "seed": self.seed,
            "window_s": self.window_s,
            "scenario": self.scenario,
            "load_average_before": list(self.load_before),
            "load_average_after": list(self.load_after),
            "wall_s": round(self.wall_s, 1),
            "skipped": self.skipped,
            "failures": [asdict(k) for k in self.kills if not k.held],
            "runs": [asdict(k) for k in self.kills],
            "ok": self.ok,
        }


def descendants(pid: int) -> dict[int, str]:
    """Every living process below ``pid`` (from /proc), with its command line."""
    kids: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
                ppid, state = int(stat.rsplit(")", 1)[1].split()[1]), stat.rsplit(")", 1)[1].split()[0]
            except (OSError, IndexError, ValueError):
                continue
            if state != "Z":
                kids.setdefault(ppid, []).append(int(d.name))
    out, todo = {}, [pid]
    while todo:
        for c in kids.get(todo.pop(), []):
            try:
                out[c] = (Path("/proc") / str(c) / "cmdline").read_bytes().replace(b"\0", b" ").decode().strip()
            except OSError:
                continue
            todo.append(c)
    return out


class Witness:
    """A second station session through the tether that notes when each telemetry message arrived:
    what the recorder was sent, to hold its recovered log against.  Every pub/sub kind the recorder
    records but the truth (which comes to the recorder's own bench-side endpoint, world user only)."""

    def __init__(self, vehicle_id: str, connect: str, security: Any) -> None:
        from drivers.link import keys
        from drivers.link.config import LinkConfig, open_session
        from drivers.link.telemetry import TelemetrySubscriber

        self.seen: list[tuple[str, int, int]] = []  # (topic, stamp_ns, arrival ns)
        self._lock = threading.Lock()
        self.session = open_session(LinkConfig("station", vehicle_id, connect=(connect,), security=security))
        self.subs = [
            TelemetrySubscriber(self.session, vehicle_id, k.name, self._note(keys.key(vehicle_id, k.name)))
            for k in keys.KINDS
            if k.pattern == "pub/sub" and k.name != "truth"
        ]

    def _note(self, topic: str) -> Any:
        def note(msg: Any) -> None:
            with self._lock:
                self.seen.append((topic, int(getattr(msg, "stamp_ns", 0) or 0), time.time_ns()))

        return note

    def close(self) -> None:
        for s in self.subs:
            s.close()
        self.session.close()


class BusWitness:
    """A listener on the run's CAN bus from before world and vehicle open it (it waits in a thread for
    the world's process and takes its ``--port``): the arrival (ns) of every frame on the bus, which is
    what the vehicle's CAN tap takes (its own frames as it sends them, everyone else's as it reads them)."""

    def __init__(self, procs: list, kind: str) -> None:
        self.arrivals: list[int] = []
        self._procs, self._kind = procs, kind
        self._stop = threading.Event()
        self.error = ""
        self._thread = threading.Thread(target=self._run, name="bus-witness", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        from drivers.bus import BusHandle
        from hil.bench_run import bench_process

        world = None
        while world is None and not self._stop.wait(0.005):
            world = bench_process(self._procs, "world")
        if world is None:
            return
        args = list(world.args)
        port = int(args[args.index("--port") + 1]) if "--port" in args else None
        try:
            handle = BusHandle(self._kind, None, port)
        except Exception as err:  # noqa: BLE001 - reported: the vehicle kill is then judged without it
            self.error = f"{type(err).__name__}: {err}"
            return
        try:
            while not self._stop.is_set():
                try:
                    msg = handle.recv(0.05)
                except Exception:  # noqa: BLE001 - counted and reopened by the handle; keep listening
                    continue
                if msg is not None and not msg.is_error_frame:
                    self.arrivals.append(time.time_ns())
        finally:
            handle.shutdown()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)


def analyse(
    kill: Kill,
    damaged: Path,
    t_kill_ns: int,
    work: Path,
    witnessed: list[tuple[str, int, int]] | None = None,
    bus_arrivals: list[int] | None = None,
) -> None:
    """Recover ``damaged``, check the result, measure the loss and look for a hole (fills ``kill``).
    ``witnessed`` (the recorder's log): (topic, stamp_ns, arrival ns) of what the witness session got;
    each one older than the bound must be in the recovered file (by topic and publish time).
    ``bus_arrivals`` (the CAN log): when each frame came on the bus; the recovered file's n frames
    (numbered 1..n) must cover every one older than the bound."""
    from drivers import logread
    from hil.damaged_logs import run_reader

    out = work / "out"
    out.mkdir(exist_ok=True)
    for p in out.iterdir():
        p.unlink()
    if not damaged.exists():
        kill.verdict = f"no file {damaged.name} after the kill"
        return
    o = run_reader("recover", damaged, damaged, out, 60.0)  # also runs `log check` on the recovered file
    kill.recovered = o.verdict == "ok"
    if not kill.recovered:
        kill.verdict = f"log recover: {o.verdict} (exit {o.rc})"
        return
    newest, numbers, have, frames = 0, [], set(), 0
    for m in logread.iter_messages(out / "recovered.mcap"):
        kill.messages += 1
        newest = max(newest, m.log_time_ns)
        have.add((m.topic, m.publish_time_ns))
        if kill.target == "recorder" and m.topic.endswith("/control"):
            numbers.append(int(m.message.step))
        elif kill.target == "vehicle" and m.schema_name in _TAP_NUMBERED:
            numbers.append(int(m.sequence))
            frames += m.schema_name == "snorkel.CanFrame"
    kill.newest_s = None if not newest else (t_kill_ns - newest) / 1e9
    if witnessed is not None:
        missing = [(t, at) for t, st, at in witnessed if st and (t, st) not in have and at <= t_kill_ns]
        kill.witnessed = sum(1 for *_, at in witnessed if at <= t_kill_ns)
        kill.missing = len(missing)
        # the loss: how long before the kill the oldest message the file lacks arrived (0: it lacks none)
        kill.loss_s = max(((t_kill_ns - at) / 1e9 for _, at in missing), default=0.0)
    elif bus_arrivals is not None:
        before = sorted(at for at in bus_arrivals if at <= t_kill_ns)
        kill.witnessed = len(before)
        n = frames
        kill.missing = max(0, len(before) - n)
        # the first frame the file lacks is the bus's (n+1)-th: the loss is its age at the kill
        kill.loss_s = (t_kill_ns - before[n]) / 1e9 if n < len(before) else 0.0
    else:
        kill.loss_s = kill.newest_s
    if not numbers:
        judged = witnessed is not None or bus_arrivals is not None
        if judged and kill.loss_s is not None and kill.loss_s <= MAX_LOSS_S:
            kill.verdict = "held"  # killed before its first chunk was written, and that was under the bound
        else:
            what = "control step" if kill.target == "recorder" else "CAN frame"
            kill.verdict = f"the recovered file holds no {what}"
        return
    numbers.sort()
    kill.first, kill.last = numbers[0], numbers[-1]
    gaps = [(a, b) for a, b in zip(numbers, numbers[1:]) if b != a + 1]
    if kill.target == "vehicle" and numbers[0] != 1:
        gaps.insert(0, (0, numbers[0]))
    if gaps:
        kill.hole = ", ".join(f"{a}->{b}" for a, b in gaps[:5]) + (f" (+{len(gaps) - 5})" if len(gaps) > 5 else "")
    if kill.hole:
        kill.verdict = f"hole in the recovered file: {kill.hole}"
    elif kill.loss_s is None or kill.loss_s > MAX_LOSS_S:
        kill.verdict = f"lost messages from {kill.loss_s} s before the kill (bound {MAX_LOSS_S:g} s)"
    else:
        kill.verdict = "held"


def kill_one(bench: Any, bus: str, secrets: Any, kill: Kill, work: Path) -> str | None:
    """One real-time bench run with ``kill.target`` SIGKILLed ``kill.after_s`` after its witness first saw it.
    Fills ``kill``; returns why the kill could not be made (None: it was made)."""
    from drivers.link.loopback import unique_vehicle_id
    from hil.bench_run import RecordedBusRun, bench_process, stop_processes
    from hil.errors import SnorkelError
    from hil.run_log import can_log_path

    log = work / f"kill-{kill.index:03d}.mcap"
    kill.vehicle_id = unique_vehicle_id("kill")
    rb = RecordedBusRun(bench, "realtime", bus, log, vehicle_id=kill.vehicle_id, secrets=secrets)
    made: dict[str, Any] = {}
    witness: list[Witness] = []
    on_bus = BusWitness(rb.procs, bus) if kill.target == "vehicle" else None

    def during(procs: list, runner: threading.Thread) -> None:
        try:
            if not rb._early.startswith("truth"):
                made["skip"] = f"the world did not start (recorder said {rb._early.strip()!r})"
                return
            if kill.target == "recorder":
                witness.append(Witness(rb.vid, rb.tether_ep, rb.station_security()))
            # the moment counts from when the witness first saw the run (under load its session
            # can take seconds to join: a kill before that would have nothing to be judged against)
            seen = (lambda: witness[0].seen) if witness else (lambda: on_bus.arrivals)
            deadline = time.monotonic() + WITNESS_WAIT_S
            while not seen() and runner.is_alive() and time.monotonic() < deadline:
                time.sleep(0.01)
            if not seen():
                made["skip"] = f"the witness saw nothing of the run within {WITNESS_WAIT_S:g} s"
                return
            time.sleep(kill.after_s)
            proc = rb.recorder if kill.target == "recorder" else bench_process(procs, "vehicle")
            if proc is None or proc.poll() is not None or not runner.is_alive():
                made["skip"] = f"the {kill.target} was not running {kill.after_s:.2f} s after the start"
                return
            made["t_kill_ns"] = time.time_ns()
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(10)
        finally:
            if witness:
                witness[0].close()
            stop_processes(procs, runner)

    try:
        rb.run(during)
    except SnorkelError:
        pass  # the bus run reports the killed / stopped processes: expected here
    finally:
        if rb.tether is not None and rb.tether.poll() is None:
            rb.tether.kill()
        if on_bus is not None:
            on_bus.close()
    if "t_kill_ns" not in made:
        return made.get("skip", "the run ended before the kill")
    time.sleep(0.2)  # a stopped child is reaped by its parent's wait; give the last ones that moment
    left = descendants(os.getpid())
    kill.orphans = [f"{pid} {cmd}" for pid, cmd in sorted(left.items())]
    damaged = log if kill.target == "recorder" else can_log_path(log)
    kill.file = str(damaged)
    if on_bus is not None and on_bus.error:
        kill.verdict = f"the bus witness could not listen: {on_bus.error}"
        return None
    analyse(
        kill,
        damaged,
        made["t_kill_ns"],
        work,
        witness[0].seen if witness else None,
        None if on_bus is None else list(on_bus.arrivals),
    )
    if kill.orphans and kill.held:
        kill.verdict = f"processes left after the run: {kill.orphans}"
    for pid in left:  # a campaign that found orphans still ends them (they are its own children)
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    return None


def campaign(
    kills: int = 100,
    seed: int = 1,
    window_s: float = 8.0,
    targets: tuple[str, ...] = TARGETS,
    scenario: str = "paper-5.1-square",
    keep: Path | None = None,
    progress: Any = None,
) -> Report:
    """``kills`` SIGKILLs, targets taken in turn, moments drawn from ``random.Random(seed)``."""
    from drivers.bus import resolve_kind
    from drivers.link.security import ensure_bench_secrets
    from hil.runner import Bench

    rng = random.Random(seed)
    bench = Bench.load(scenario, None, seed=seed)
    if bench.scenario.duration_s < window_s + 5:
        from hil.errors import UsageError

        raise UsageError(
            f"--window-s: expected less than the scenario's {bench.scenario.duration_s:g} s minus 5 s, got {window_s:g}"
        )
    bus = resolve_kind("auto")
    rep = Report([], seed, window_s, scenario, os.getloadavg())
    t0 = time.monotonic()
    work = Path(tempfile.mkdtemp(prefix="recorder-kills-")) if keep is None else keep
    work.mkdir(parents=True, exist_ok=True)
    try:
        secrets = ensure_bench_secrets(work / "secrets")
        i = 0
        while len(rep.kills) < kills and len(rep.skipped) <= kills:
            kill = Kill(i, targets[i % len(targets)], round(rng.uniform(0.0, window_s), 3))
            i += 1
            why = kill_one(bench, bus, secrets, kill, work)
            if why is not None:
                rep.skipped.append(f"#{kill.index} {kill.target}: {why}")
            else:
                rep.kills.append(kill)
                if progress is not None:
                    progress(kill)
            if keep is None:
                for p in work.glob("kill-*.mcap"):
                    p.unlink()
    finally:
        if keep is None:
            shutil.rmtree(work, ignore_errors=True)
    rep.load_after = os.getloadavg()
    rep.wall_s = time.monotonic() - t0
    return rep
