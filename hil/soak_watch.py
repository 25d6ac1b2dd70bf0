"""What the soak watches besides the bus (hil/soak.py):

- :class:`VehicleWatch`: a session straight to the vehicle's link endpoint (not through the tether,
  so a cut does not blind it) that keeps every event and mode message the vehicle publishes, with
  its arrival time.  It declares no presence: the vehicle's station is the scripted one only.
- :class:`ProcSampler`: RSS, open file descriptors and threads of every process of the run, read
  from /proc every ``period_s``; :func:`growth` judges them after a warm-up.
"""

from __future__ import annotations

import os
import statistics
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from drivers import proto
from drivers.link.config import LinkConfig, open_session
from drivers.link.telemetry import TelemetrySubscriber


class VehicleWatch:
    def __init__(self, vehicle_id: str, connect: str, *, security: Any = None) -> None:
        self.session = open_session(LinkConfig("station", vehicle_id, connect=(connect,), security=security))
        self._lock = threading.Lock()
        #: (wall s at arrival, Event)
        self.events: list[tuple[float, proto.Event]] = []
        #: (wall s at arrival, sim_time_s, mode)
        self.modes: list[tuple[float, float, str]] = []
        self._subs = [
            TelemetrySubscriber(self.session, vehicle_id, "events", self._event),
            TelemetrySubscriber(self.session, vehicle_id, "mode", self._mode),
        ]

    def _event(self, msg: proto.Event) -> None:
        with self._lock:
            self.events.append((time.time(), msg))

    def _mode(self, msg: Any) -> None:
        with self._lock:
            self.modes.append((time.time(), float(msg.sim_time_s), str(msg.mode)))

    def mode_now(self) -> str:
        with self._lock:
            return self.modes[-1][2] if self.modes else ""

    def close(self) -> None:
        for s in self._subs:
            s.close()
        self.session.close()


@dataclass
class ProcSeries:
    """Samples of one process: (monotonic s, RSS bytes, open fds, threads)."""

    name: str
    pid: int
    samples: list[tuple[float, int, int, int]] = field(default_factory=list)


def read_proc(pid: int) -> tuple[int, int, int] | None:
    """(RSS bytes, open fds, threads) of ``pid`` from /proc, or None once it is gone or has exited
    (a zombie not yet reaped has a status without VmRSS: counted as 0 MiB, its sample pulled the
    RSS slope of a 30-minute soak down)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            status = f.read()
        fds = len(os.listdir(f"/proc/{pid}/fd"))
    except (FileNotFoundError, ProcessLookupError):
        return None
    rss: int | None = None
    threads = 0
    for line in status.splitlines():
        if line.startswith("VmRSS:"):
            rss = int(line.split()[1]) * 1024
        elif line.startswith("Threads:"):
            threads = int(line.split()[1])
    return None if rss is None else (rss, fds, threads)


class ProcSampler:
    def __init__(self, period_s: float = 2.0) -> None:
        self.period_s = period_s
        self.series: dict[str, ProcSeries] = {}
        self.load_1min: list[float] = []  # the machine's 1-minute load average at each sample
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="soak-proc-sampler", daemon=True)

    def add(self, name: str, pid: int) -> None:
        with self._lock:
            self.series.setdefault(name, ProcSeries(name, pid))

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            self.sample()

    def sample(self) -> None:
        now = time.monotonic()
        self.load_1min.append(os.getloadavg()[0])
        with self._lock:
            series = list(self.series.values())
        for s in series:
            got = read_proc(s.pid)
            if got is not None:
                s.samples.append((now, *got))

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(5)


def udp_sockets(pid: int) -> list[dict[str, Any]]:
    """UDP sockets of ``pid`` with their kernel drop counters (/proc/self/net/udp of this namespace)."""
    inodes = set()
    try:
        for fd in os.listdir(f"/proc/{pid}/fd"):
            try:
                link = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if link.startswith("socket:["):
                inodes.add(link[8:-1])
    except OSError:
        return []
    from drivers.bus import udp_socket_table

    return [row for row in udp_socket_table() if row["inode"] in inodes]


def _slope_per_min(ts: list[float], ys: list[float]) -> float:
    """Least-squares slope of ys over ts (s), per minute."""
    n = len(ts)
    mt, my = sum(ts) / n, sum(ys) / n
    var = sum((t - mt) ** 2 for t in ts)
    return 0.0 if var == 0 else 60.0 * sum((t - mt) * (y - my) for t, y in zip(ts, ys)) / var


def growth(series: ProcSeries, after_s: float) -> dict[str, float | int]:
    """Figures of ``series`` after ``after_s`` (monotonic): RSS max-min and slope, fds and threads
    max-min, and the values at warm-up end and at the last sample."""
    rows = [r for r in series.samples if r[0] >= after_s]
    if len(rows) < 3:
        return {"samples": len(rows)}
    ts = [r[0] for r in rows]
    rss = [r[1] / 2**20 for r in rows]
    fds = [r[2] for r in rows]
    thr = [r[3] for r in rows]
    return {
        "samples": len(rows),
        "rss_mib_first": round(rss[0], 2),
        "rss_mib_last": round(rss[-1], 2),
        "rss_mib_span": round(max(rss) - min(rss), 2),
        "rss_mib_per_min": round(_slope_per_min(ts, rss), 3),
        "fds_first": fds[0],
        "fds_span": max(fds) - min(fds),
        "fds_growth": _thirds_growth(fds),
        "fds_last": fds[-1],
        "threads_first": thr[0],
        "threads_span": max(thr) - min(thr),
        "threads_growth": _thirds_growth(thr),
        "threads_last": thr[-1],
    }


def _thirds_growth(values: list[int]) -> float:
    """Median of the last third of ``values`` minus the median of the first third: what stayed
    open, not a burst that came and went (a reconnect's sockets, a command pool's threads)."""
    k = max(1, len(values) // 3)
    return float(statistics.median(values[-k:]) - statistics.median(values[:k]))
