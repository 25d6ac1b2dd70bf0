"""`snorkel-hil soak`: the real-time bench under a seeded mix of everything an operator and a bad
day can do to it, for N minutes, with checks throughout (issue 14, "Soak").

The bench is the one `bench --headless --transport realtime` runs (hil/bench_run.py
RecordedBusRun: tether, `snorkel-hil record`, world and vehicle as processes on the udp bus in
this process's private network namespace), except that a station takes part: the vehicle starts
disarmed and goes to failsafe when the station's link is lost.  That station is the scripted one of
hil/soak_client.py, through the tether, at 20 Hz; the schedule is hil/soak_schedule.py's; the
tether is cut through its control socket (drivers/link/tether_control.py); malformed frames go on
the bus from a raw python-can writer (hil/soak_bus.py), which also reads every thruster frame.

Checks (each a verdict in the report; exit 0 only if all hold):

- ``commands``: every command sent got exactly one outcome, its reply (same id, one reply per id)
  or the client's timeout; none is left without; every bad input was rejected (or timed out).
- ``failsafe``: every long cut (longer than ``failsafe_s + lease``) put the vehicle in failsafe
  within ``FAILSAFE_BOUND_S`` of the cut; no short cut (shorter than the lease) did.
- ``no_thrust``: at every control step the vehicle was disarmed (that step and its neighbours, as
  its mode messages say), every thrust setpoint it sent on the bus is 0; and from the world's side,
  once disarmed for SPIN_DOWN_STEPS, every true propeller speed (the world's truth in the log) is
  below SPUN_DOWN_RAD_S, except a propeller its board reports stuck (a prop_stuck fault keeps its
  speed: the fault, not the vehicle).  In failsafe the same for the thrusters the failsafe action
  stops (hold_depth: the horizontal ones).  The steps judged are counted: none judged is a failure.
- ``log``: `snorkel-hil log check` passes on the run's MCAP; it holds every command sent and one
  reply record per command; every event the vehicle published (its own list, from its stats at
  exit) is in it once, those published while a cut held the recorder's link through the tether
  too (the link recovers them from the vehicle's cache once back: drivers/link/telemetry.py), and
  it holds no event the vehicle did not publish.  Missing ones are timed by a session straight
  to the vehicle, which no cut touches, and reported by whether a cut held them (a diagnosis only).
- ``bad_frames``: world and vehicle counted every malformed frame meant for them, per kind never
  more than was sent, and in all short of it by no more than the datagrams the kernel dropped on
  their bus sockets (/proc/net/udp ``drops``, read while they run: under load a udp bus drops).
- ``resources``: after ``warmup_s`` (a third of the run, at least 1 min, at most 5 min: by then the vehicle's
  history of 4096 command replies, drivers/link/commands.py, is full; until then it grows
  ~0.3 MiB/min at 20 Hz, and its events cache of drivers/link/telemetry.py fills in under a
  minute) each bench process's RSS
  grows at most ``RSS_SLOPE_MIB_PER_MIN`` (least squares; its max-min span is reported);
  open fds and threads grow at most ``FDS_GROWTH`` / ``THREADS_GROWTH`` (median of the last third
  of the samples minus that of the first: a cut's reconnect or a burst of commands opens and
  closes sockets and threads, and under load a burst can be 10 threads wide; what stays open is
  a leak). Their max-min spans are reported.  What grows by design: world and vehicle keep their per-step run
  record in memory for the file they write at exit (hil/record.py, Python float lists: ~15 and
  ~29 values a step, some 0.3 and 0.6 MiB/min at 10 Hz) and the vehicle its list of events (one
  per command: ~0.2 MiB/min at 20 Hz); a leak of 2.5 kB per command would exceed the slope.
  The soak process itself keeps everything it judges and is reported, not judged.
- ``processes``: when it ends, no process of the run is left (its pids and any process naming its
  vehicle id).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

from hil import soak_schedule
from hil.errors import SnorkelError

#: Failsafe after a long cut: within failsafe_s + the Zenoh lease + this slack (s).
FAILSAFE_SLACK_S = 1.0
#: Resource bounds after warm-up (see the module docstring).
RSS_SLOPE_MIB_PER_MIN = 3.0
FDS_GROWTH = 4
THREADS_GROWTH = 4
#: The default warm-up before the resource figures are judged: a third of the run, but no less than
#: the minute the vehicle's events cache takes to fill (at 20 Hz commands it grows the vehicle's RSS
#: at 2.3-3.4 MiB/min until then: a 1-minute soak, judged after 20 s, failed on it with no leak) and
#: no more than 5 min (the command-reply history is full after 3.4 min).
WARMUP_MIN_S, WARMUP_MAX_S = 60.0, 300.0
#: The shortest soak: the default warm-up and at least as long again judged after it (min).
MIN_MINUTES = 2 * WARMUP_MIN_S / 60.0


def default_warmup_s(duration_s: float) -> float:
    return min(WARMUP_MAX_S, max(WARMUP_MIN_S, duration_s / 3))


#: A thrust setpoint this small is zero (the DBC's 0.01 N quantum).
ZERO_N = 0.006
#: World side: a stopped propeller, SPIN_DOWN_STEPS control steps after the stop, turns slower than
#: this (1 % of prop_speed_max_rad_s: 1e-4 of the thrust).  The zero setpoint of step k reaches the
#: world for step k + 1, then the speed loop (time constant 0.1 s, configs/thrusters.toml) decays:
#: 6 steps = 1 + 5 time constants, e^-5 of full speed = 2.1 rad/s (measured with 5: 5.75 = 314 e^-4).
SPIN_DOWN_STEPS, SPUN_DOWN_RAD_S = 6, 3.14
#: A missing event published within this long after a cut's start and before the scripted station
#: sees the vehicle again after its restore (+ this margin) is reported as one a cut held (s).
LINK_MARGIN_S = 1.0
#: Words of the vehicle loop's events (hil/transport/vehicle_loop.py) that mean queued frames went
#: uncounted or were drained: reported beside a bad-frame shortfall.
LOSSY_LOOP_EVENTS = ("reopening the bus handle", "receive error", "stalled")
#: Base scenario: its references and plant; the soak copies it with its own duration.
BASE_SCENARIO = "paper-5.1-square"


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def soak_scenario(folder: Path, duration_s: float) -> Path:
    """A copy of BASE_SCENARIO lasting ``duration_s`` (a .toml in ``folder``)."""
    from hil.config import scenario_copy

    return scenario_copy(BASE_SCENARIO, duration_s, folder, "soak", min(40.0, duration_s / 4))


def _cmdline_port(pid: int) -> int | None:
    """The ``--port`` a bus process of the run was given (last one wins, as in argparse)."""
    try:
        args = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return None
    port = None
    for a, b in zip(args, args[1:]):
        if a == b"--port":
            port = int(b)
    return port


def _left_over(pids: list[int], vehicle_id: str) -> list[str]:
    """Processes of the run still alive: its pids (not zombies) and anything naming its vehicle id."""
    out = []
    me = os.getpid()
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == me:
            continue
        pid = int(entry)
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except (OSError, IndexError):
            continue
        if state == "Z":
            continue
        if pid in pids or vehicle_id in cmd:
            out.append(f"{pid}: {cmd[:120]}")
    return out


class Soak:
    """One soak run; :meth:`run` returns the report (``ok`` and a verdict per check)."""

    def __init__(
        self,
        minutes: float,
        seed: int,
        *,
        log: Path,
        secrets: Any = None,
        warmup_s: float | None = None,
        sample_s: float = 2.0,
    ) -> None:
        self.minutes = minutes
        self.seed = seed
        self.log = log
        self.secrets = secrets
        self.duration_s = minutes * 60.0
        self.warmup_s = warmup_s if warmup_s is not None else default_warmup_s(self.duration_s)
        self.sample_s = sample_s
        self.lease_s = 0.5  # drivers.link.config DEFAULT_LEASE_MS, the vehicle's link lease
        self.failsafe_s = 1.0  # `snorkel-hil vehicle --failsafe-s` default
        self.failsafe_action = "hold_depth"
        self.cut_log: list[dict[str, float | bool]] = []
        self.rearms: list[dict[str, Any]] = []
        self.errors: list[str] = []

    # ---------------------------------------------------------------- the run
    def run(self) -> dict[str, Any]:
        from drivers import netns
        from drivers.bus import resolve_kind
        from drivers.link.config import DEFAULT_LEASE_MS
        from drivers.link.loopback import free_port, unique_vehicle_id
        from hil.bench_run import RecordedBusRun
        from hil.controllers import NAMES as CONTROLLERS
        from hil.operator import PRESET_SCENARIOS
        from hil.runner import Bench
        from hil.soak_watch import ProcSampler

        self.lease_s = DEFAULT_LEASE_MS / 1000.0
        kind = resolve_kind("auto")
        if kind == "udp" and not netns.in_private_netns():
            raise SnorkelError("soak: a udp bus needs the private network namespace (run it as `snorkel-hil soak`)")
        tmp = Path(tempfile.mkdtemp(prefix="snorkel-soak-"))
        try:  # the soak scenario's folder goes whatever happens (a failed or interrupted soak too)
            bench = Bench.load(str(soak_scenario(tmp, self.duration_s)), None, None, self.seed)
            self.period_s = bench.ctrl.control_period_s
            self.schedule = soak_schedule.build(
                self.duration_s,
                self.seed,
                dofs=tuple(bench.controllers),
                controllers=tuple(CONTROLLERS),
                presets=PRESET_SCENARIOS,
                failsafe_s=self.failsafe_s,
                lease_s=self.lease_s,
            )
            self.control_port = free_port()
            self.vid = unique_vehicle_id("soak")
            self.rb = RecordedBusRun(
                bench,
                "realtime",
                kind,
                self.log,
                vehicle_id=self.vid,
                headless=False,  # a station takes part: disarmed at start, failsafe on link loss
                secrets=self.secrets,
                extra_tether=["--control", str(self.control_port)],
                end_on_failure=True,  # no one restarts a crashed world or vehicle here: the soak has failed
            )
            self.kind = kind
            self.sampler = ProcSampler(self.sample_s)
            self.sampler.add("soak", os.getpid())
            t0 = time.monotonic()
            record, info = self.rb.run(self._during)
            self.wall_s = time.monotonic() - t0
            self.sampler.close()
            self.info = info or {}
            time.sleep(0.5)
            return self._report()
        finally:
            shutil.rmtree(tmp, ignore_errors=True)

    def _during(self, procs: list, runner: threading.Thread) -> None:
        from drivers.can_codec import CanCodec
        from hil.soak_bus import BadFrameWriter, ThrustWatch
        from hil.soak_client import ScriptedStation
        from hil.soak_watch import VehicleWatch, udp_sockets

        while len(procs) < 2 and runner.is_alive():
            time.sleep(0.02)
        names = ("vehicle", "world")  # hil.transport.bus_run starts the vehicle first
        for name, p in zip(names, procs):
            self.sampler.add(name, p.pid)
        self.sampler.add("tether", self.rb.tether.pid)
        if self.rb.recorder is not None:
            self.sampler.add("recorder", self.rb.recorder.pid)
        self.pids = [p.pid for p in procs] + [self.rb.tether.pid] + ([self.rb.recorder.pid] if self.rb.recorder else [])
        self.sampler.start()
        codec = CanCodec()
        port = _cmdline_port(procs[0].pid)
        sec = None if self.secrets is None else self.secrets.for_role("station")
        self.watch = VehicleWatch(self.vid, self.rb.vehicle_ep, security=sec)
        self.thrust = ThrustWatch(self.kind, port, codec)
        self.writer = BadFrameWriter(self.kind, port, codec)
        assert self.rb.station_log is not None
        self.station = ScriptedStation(self.vid, self.rb.tether_ep, self.rb.station_log, security=sec)
        try:
            if not self.station.vehicle.wait(True, 30.0):
                self.errors.append("the scripted station never saw the vehicle")
            self._play(runner)
            # the kernel's drops on the bus sockets of world and vehicle, while they still run
            self.udp_socks = {n: udp_sockets(p.pid) for n, p in zip(names, procs)}
        except BaseException:  # Ctrl-C / SIGTERM: the bench stops now, not at the scenario's end
            self.rb.stop_bus()
            raise
        finally:
            self.station.close()  # waits for every outcome
            runner.join()
            self.watch.close()
            self.thrust.close()
            self.writer.close()

    def _play(self, runner: threading.Thread) -> None:
        from drivers.link.tether_control import control

        sch = self.schedule
        timeline: list[tuple[float, int, Any]] = [(c.at_s, 2, c) for c in sch.commands]
        timeline += [(c.at_s, 0, ("cut", c)) for c in sch.cuts] + [(c.restore_s, 1, ("restore", c)) for c in sch.cuts]
        timeline += [(b.at_s, 3, b) for b in sch.bad_frames]
        timeline.sort(key=lambda e: (e[0], e[1]))
        t0 = time.monotonic()
        self.t0_wall = time.time()
        lag_max = 0.0
        for at_s, _order, item in timeline:
            if not runner.is_alive():
                self.errors.append(f"the bench ended early, at {time.monotonic() - t0:.1f} s of the schedule")
                break
            wait = t0 + at_s - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            else:
                lag_max = max(lag_max, -wait)
            if isinstance(item, soak_schedule.Command):
                if item.why == "rearm_after_cut":
                    threading.Thread(target=self._rearm, args=(item,), daemon=True).start()
                else:
                    self.station.send(item.kind, item.fields, item.why, item.expect_applied)
            elif isinstance(item, soak_schedule.BadFrames):
                self.writer.burst(item.count, item.seed)
            else:
                action, cut = item
                before = time.time()
                answer = control("127.0.0.1", self.control_port, action)
                if not answer.get("ok") or answer.get("cut") != (action == "cut"):
                    self.errors.append(f"tether control {action!r}: {answer}")
                if action == "cut":
                    self.cut_log.append({"at_wall": before, "long": cut.long, "duration_s": cut.duration_s})
                else:
                    self.cut_log[-1]["restore_wall"] = time.time()
        self.schedule_lag_max_s = lag_max
        for t in list(threading.enumerate()):
            if t.name.startswith("soak-rearm"):
                t.join(15)

    def _rearm(self, item: soak_schedule.Command) -> None:
        """After a cut: wait for the link (the scripted station sees the vehicle), then re-arm,
        retrying until the vehicle applies it."""
        threading.current_thread().name = "soak-rearm"
        t = time.time()
        back = self.station.vehicle.wait(True, 15.0)
        out = self.station.send_until_applied("rearm", {}, item.why, 10.0)
        self.rearms.append({"at_wall": t, "link_back": back, "link_back_wall": time.time(), "applied": out is not None})
        if self.cut_log and "link_back_wall" not in self.cut_log[-1]:
            self.cut_log[-1]["link_back_wall"] = time.time()

    # ---------------------------------------------------------------- the checks
    def _report(self) -> dict[str, Any]:
        from hil.soak_watch import growth

        checks: dict[str, dict[str, Any]] = {}
        checks["commands"] = self._check_commands()
        checks["failsafe"] = self._check_failsafe()
        checks["no_thrust"] = self._check_thrust()
        checks["log"] = self._check_log()
        checks["bad_frames"] = self._check_bad_frames()
        warm = self.sampler.series["soak"].samples[0][0] + self.warmup_s if self.sampler.series["soak"].samples else 0.0
        res: dict[str, Any] = {}
        bad = []
        for name, s in self.sampler.series.items():
            g = growth(s, warm)
            res[name] = g
            if name == "soak":
                continue  # the harness itself keeps every outcome, event and frame it judges: reported only
            if g.get("samples", 0) < 3:
                bad.append(f"{name}: {g.get('samples', 0)} samples after warm-up")
                continue
            if g["rss_mib_per_min"] > RSS_SLOPE_MIB_PER_MIN:
                bad.append(f"{name}: RSS {g['rss_mib_per_min']} MiB/min, span {g['rss_mib_span']} MiB")
            if g["fds_growth"] > FDS_GROWTH or g["threads_growth"] > THREADS_GROWTH:
                bad.append(
                    f"{name}: fds grew {g['fds_growth']} (span {g['fds_span']}), "
                    f"threads grew {g['threads_growth']} (span {g['threads_span']})"
                )
        checks["resources"] = {
            "ok": not bad,
            "problems": bad,
            "warmup_s": self.warmup_s,
            "bounds": {
                "rss_mib_per_min": RSS_SLOPE_MIB_PER_MIN,
                "fds_growth": FDS_GROWTH,
                "threads_growth": THREADS_GROWTH,
            },
            "processes": res,
        }
        left = _left_over(getattr(self, "pids", []), self.vid)
        checks["processes"] = {"ok": not left, "left": left}
        ok = all(c["ok"] for c in checks.values()) and not self.errors
        return {
            "ok": ok,
            "minutes": self.minutes,
            "seed": self.seed,
            "wall_s": round(self.wall_s, 1),
            "log": str(self.log),
            "vehicle_id": self.vid,
            "load_average": list(os.getloadavg()),
            "load_1min_during": {
                "min": round(min(self.sampler.load_1min, default=0.0), 2),
                "mean": round(sum(self.sampler.load_1min) / max(1, len(self.sampler.load_1min)), 2),
                "max": round(max(self.sampler.load_1min, default=0.0), 2),
                "cores": os.cpu_count(),
            },
            "schedule": self.schedule.counts(),
            "schedule_lag_max_s": round(getattr(self, "schedule_lag_max_s", 0.0), 3),
            "errors": self.errors,
            "checks": checks,
        }

    def _check_commands(self) -> dict[str, Any]:
        outs = list(self.station.outcomes.values())
        open_ = [o.id for o in outs if o.done_s is None]
        answered = [o for o in outs if o.done_s is not None and not o.timed_out]
        timed_out = [o for o in outs if o.timed_out]
        wrong_id = [o.id for o in answered if o.reply_id != o.id]
        multi = {i: n for i, n in self.station.replies_per_id.items() if n != 1}
        bad_applied = [o.id for o in answered if o.expect_applied is False and o.applied]
        rtts = sorted(o.rtt_s for o in answered if o.rtt_s is not None)
        by_why: dict[str, dict[str, int]] = {}
        for o in outs:
            d = by_why.setdefault(o.why, {"sent": 0, "applied": 0, "rejected": 0, "timed_out": 0})
            d["sent"] += 1
            d["timed_out" if o.timed_out else ("applied" if o.applied else "rejected")] += 1
        cmds = self.schedule.commands
        span = max(1e-9, cmds[-1].at_s - cmds[0].at_s) if cmds else 1.0
        return {
            "ok": not open_ and not wrong_id and not multi and not bad_applied and bool(outs),
            "sent": len(outs),
            "rate_hz": round(len(outs) / span, 2),
            "answered": len(answered),
            "timed_out": len(timed_out),
            "lost": len(open_),
            "wrong_reply_id": len(wrong_id),
            "replies_not_one": len(multi),
            "bad_inputs_applied": bad_applied,
            "rtt_ms_p50": round(1e3 * rtts[len(rtts) // 2], 1) if rtts else None,
            "rtt_ms_max": round(1e3 * rtts[-1], 1) if rtts else None,
            "by_purpose": by_why,
            "rearms": self.rearms,
        }

    def _failsafe_events(self) -> list[float]:
        """Wall times (s, the vehicle's stamp) of every FAILSAFE event the vehicle published."""
        return [e.stamp_ns / 1e9 for _rx, e in self.watch.events if e.text.startswith("FAILSAFE")]

    def _check_failsafe(self) -> dict[str, Any]:
        fs = self._failsafe_events()
        bound = self.failsafe_s + self.lease_s + FAILSAFE_SLACK_S
        latencies, problems = [], []
        for c in self.cut_log:
            end = float(c.get("link_back_wall", c.get("restore_wall", c["at_wall"]))) + 1.0
            hits = [t for t in fs if c["at_wall"] <= t <= end]
            if c["long"]:
                if not hits:
                    problems.append(f"long cut at +{c['at_wall'] - self.t0_wall:.1f} s: no failsafe")
                    continue
                lat = hits[0] - float(c["at_wall"])
                latencies.append(lat)
                if lat > bound:
                    problems.append(f"long cut at +{c['at_wall'] - self.t0_wall:.1f} s: failsafe after {lat:.2f} s")
            elif hits:
                problems.append(f"short cut at +{c['at_wall'] - self.t0_wall:.1f} s ({c['duration_s']} s): failsafe")
        longs = sum(bool(c["long"]) for c in self.cut_log)
        return {
            "ok": not problems and longs > 0,
            "bound_s": bound,
            "long_cuts": longs,
            "short_cuts": len(self.cut_log) - longs,
            "failsafes": len(fs),
            "latency_s_max": round(max(latencies), 3) if latencies else None,
            "latency_s_min": round(min(latencies), 3) if latencies else None,
            "rearms_applied": sum(r["applied"] for r in self.rearms),
            "problems": problems,
        }

    def _check_thrust(self) -> dict[str, Any]:
        """Vehicle side (its setpoint frames on the bus) at every step whose neighbours share its
        stopped mode, and world side (the true propeller speeds, hil.world's truth in the log) once
        the mode has held SPIN_DOWN_STEPS (one for the bus, five of the speed loop's 0.1 s), on
        every propeller not reported stuck (FAULT_STUCK: a prop_stuck fault keeps its speed)."""
        from drivers import logread
        from drivers.errors import LogError
        from drivers.link import keys
        from drivers.nodes import FAULT_STUCK
        from hil.soak_bus import STEP_MODULO

        mode_at: dict[int, str] = {}
        for _rx, sim_t, mode in self.watch.modes:
            mode_at.setdefault(round(sim_t / self.period_s) % STEP_MODULO, mode)
        stopped = (0, 1) if self.failsafe_action != "zero_thrust" else (0, 1, 2, 3)

        def held(k: int, before: int, after: int) -> str | None:
            """The stopped mode held from step k - before to k + after, or None."""
            m = mode_at.get(k)
            if m not in ("disarmed", "failsafe"):
                return None
            return m if all(mode_at.get(j) == m for j in range(k - before, k + after + 1)) else None

        judged = {"disarmed": 0, "failsafe": 0}
        problems = []
        for k, sp in sorted(self.thrust.setpoints_N.items()):
            m = held(k, 1, 1)
            if m is None:
                continue
            idx = (0, 1, 2, 3) if m == "disarmed" else stopped
            judged[m] += 1
            if any(sp[i] is not None and abs(sp[i]) > ZERO_N for i in idx):  # type: ignore[arg-type]
                problems.append(f"step {k} {m}: setpoints {sp} N")
        world = {"disarmed": 0, "failsafe": 0}
        stuck_excluded = 0
        omega_max = 0.0
        try:
            topic = f"{keys.root(self.vid)}/truth"
            for msg in logread.iter_messages(self.log, topics=[topic], log_time_order=False):
                k = round(msg.message.sim_time_s / self.period_s) % STEP_MODULO
                m = held(k, SPIN_DOWN_STEPS, 0)
                if m is None:
                    continue
                idx = (0, 1, 2, 3) if m == "disarmed" else stopped
                near = [self.thrust.fault_bits.get(j, [0] * 4) for j in range(k - SPIN_DOWN_STEPS, k + 3)]
                free = [i for i in idx if not any(b[i] & FAULT_STUCK for b in near)]
                stuck_excluded += len(idx) - len(free)
                world[m] += 1
                w = [abs(msg.message.prop_speed_rad_s[i]) for i in free]
                omega_max = max([omega_max, *w])
                if any(x > SPUN_DOWN_RAD_S for x in w):
                    problems.append(f"step {k} {m}: true propeller speeds {list(msg.message.prop_speed_rad_s)} rad/s")
        except LogError as err:
            problems.append(f"truth unreadable: {err}")
        return {
            "ok": not problems
            and judged["disarmed"] > 0
            and judged["failsafe"] > 0
            and world["disarmed"] > 0
            and world["failsafe"] > 0
            and self.thrust.error is None,
            "steps_judged": judged,
            "world_steps_judged": world,
            "world_true_speed_rad_s_max": round(omega_max, 4),
            "world_bound_rad_s": SPUN_DOWN_RAD_S,
            "world_stuck_propellers_excluded": stuck_excluded,
            "failsafe_action": self.failsafe_action,
            "thruster_frames": self.thrust.frames,
            "problems": problems[:20],
            "problem_count": len(problems),
            "reader_error": None if self.thrust.error is None else str(self.thrust.error),
        }

    def _check_log(self) -> dict[str, Any]:
        from drivers import logread
        from drivers.errors import LogError
        from drivers.link import keys
        from hil.transport.bus_run import snorkel_command

        res: dict[str, Any] = {"ok": False, "log_ok": self.rb.log_ok}
        chk = subprocess.run(snorkel_command() + ["log", "check", str(self.log)], capture_output=True, text=True)
        res["log_check_exit"] = chk.returncode
        if chk.returncode != 0:
            res["log_check"] = (chk.stdout + chk.stderr)[-2000:]
        root = keys.root(self.vid)
        cmd_t, rep_t, ev_t = f"{root}/{keys.STATION_COMMAND_LOG}", f"{root}/{keys.STATION_REPLY_LOG}", f"{root}/events"
        cmds: set[str] = set()
        replies: dict[str, int] = {}
        events: Counter[tuple[int, str]] = Counter()
        try:
            for m in logread.iter_messages(self.log, topics=[cmd_t, rep_t, ev_t], log_time_order=False):
                if m.topic == cmd_t:
                    cmds.add(m.message.id)
                elif m.topic == rep_t:
                    replies[m.message.id] = replies.get(m.message.id, 0) + 1
                else:
                    events[(m.message.stamp_ns, m.message.text)] += 1
        except LogError as err:
            res["error"] = str(err)
            return res
        sent = set(self.station.outcomes)
        res["commands_missing"] = len(sent - cmds)
        res["replies_missing"] = len(sent - set(replies))
        res["replies_not_one"] = sum(1 for i in sent if replies.get(i, 0) != 1)
        windows = []
        for c in self.cut_log:
            back = float(c.get("link_back_wall", c.get("restore_wall", c["at_wall"])))
            windows.append((float(c["at_wall"]) - 0.1, back + LINK_MARGIN_S))
        # the vehicle's own list of what it published (its stats at exit) is the truth; the direct
        # session gives each its stamp (a sample whose source is empty is not an Event: another
        # kind's message that arrived on the events subscriber, counted apart)
        published = Counter(self.info.get("stats", {}).get("vehicle", {}).get("link_events", []))
        in_log: Counter[str] = Counter()
        for (_stamp, text), n in events.items():
            in_log[text] += n
        genuine = [(e.stamp_ns, e.text) for _rx, e in self.watch.events if e.source]
        stamp = {text: ns for ns, text in genuine}
        lost, in_cut = [], 0
        for text, n in (published - in_log).items():
            lost += [text[:100]] * n
            ns = stamp.get(text)
            if ns is not None and any(a <= ns / 1e9 <= b for a, b in windows):
                in_cut += n
        res.update(
            events_published=sum(published.values()),
            events_in_log=sum(in_log.values()),
            events_in_log_not_published=sum((in_log - published).values()),
            events_in_log_twice=sum(n - 1 for n in events.values() if n > 1),
            events_missing=len(lost),
            events_missing_examples=lost[:5],
            events_missing_published_during_cuts=in_cut,
            direct_session_events=len(genuine),
            direct_session_missed=sum((published - Counter(t for _ns, t in genuine)).values()),
            direct_session_foreign=len(self.watch.events) - len(genuine),
        )
        res["ok"] = (
            chk.returncode == 0
            and self.rb.log_ok
            and res["commands_missing"] == 0
            and res["replies_missing"] == 0
            and res["replies_not_one"] == 0
            and bool(published)
            and not lost
            and res["events_in_log_not_published"] == 0
            and res["events_in_log_twice"] == 0
        )
        return res

    def _check_bad_frames(self) -> dict[str, Any]:
        from hil.soak_bus import expected_counts, own_ids

        own = own_ids(self.writer.codec)
        stats = self.info.get("stats", {})
        res: dict[str, Any] = {"sent": self.writer.by_kind(), "ok": True}
        for side in ("world", "vehicle"):
            exp = expected_counts(self.writer.sent, own[side])
            got = stats.get(side, {}).get("bad_frames", {})
            counted = {k: got.get(k, 0) for k in exp}
            short = sum(exp.values()) - sum(counted.values())
            socks = getattr(self, "udp_socks", {}).get(side, [])
            # sockets a reopen of the bus handle closed are no longer in /proc: the handle kept their drops
            closed = stats.get(side, {}).get("bus_handle", {}).get("closed_kernel_drops", 0)
            drops = sum(x["drops"] for x in socks) + closed
            over = {k: (counted[k], n) for k, n in exp.items() if counted[k] > n}
            res[side] = {
                "expected": exp,
                "counted": counted,
                "short": short,
                "kernel_drops": drops,
                "udp_sockets": len(socks),  # none found: its drops are unknown, so no shortfall is allowed for
                "over": over,
                # for a shortfall's diagnosis: the handle's counters and the loop's own events that lose
                # queued frames (a reopen of the bus handle, a receive error, a stall's drain)
                "bus_handle": stats.get(side, {}).get("bus_handle", {}),
                "loop_events": [
                    e
                    for e in stats.get(side, {}).get("events", [])
                    if isinstance(e, str) and any(w in e for w in LOSSY_LOOP_EVENTS)
                ],
            }
            # a frame the kernel dropped never reached the process: short by at most its drops
            if not exp or over or short > drops:
                res["ok"] = False
        return res
