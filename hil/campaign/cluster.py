"""Where a campaign runs: a Dask distributed client (docs/campaigns.md).

- no address: an embedded LocalCluster, worker processes with one thread each, scheduler and
  workers on 127.0.0.1 with random ports, no dashboard (nothing listens beyond loopback); the
  workers fork from a forkserver that has loaded the bench once (start_forkserver);
- an address: an existing `dask scheduler`. Dask's comm carries pickles, so whoever reaches the
  scheduler runs code: plain tcp:// is refused unless the host is a loopback address; any other
  host needs tls:// with the bench CA's certificates (drivers.link.security, `secrets/`);
- every worker must run the same code: package version and git revision (with a digest of any
  uncommitted change) are compared with this process's, and a mismatch is refused by name; each
  task checks again (check_same_code), which covers workers that join later.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import ipaddress
import os
import socket
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from hil.errors import SnorkelError

REPO = Path(__file__).resolve().parents[2]


class ClusterError(SnorkelError):
    """The cluster could not be reached, is not safe to use, or runs other code."""


def code_identity() -> dict[str, str]:
    """Package version and git revision of the code this process runs ("+<digest>" if dirty)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        ver = version("snorkel-hil")
    except PackageNotFoundError:
        ver = "not installed"
    rev = "no git checkout"
    if (REPO / ".git").exists():
        try:
            head = subprocess.run(
                ["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, check=True
            ).stdout.strip()
            diff = subprocess.run(
                ["git", "-C", str(REPO), "diff", "HEAD", "--", "hil", "drivers", "configs"],
                capture_output=True,
                timeout=10,
                check=True,
            ).stdout
            rev = head + (f"+{hashlib.sha1(diff).hexdigest()[:12]}" if diff else "")
        except (OSError, subprocess.SubprocessError) as err:
            rev = f"git failed: {err}"
    return {"version": ver, "revision": rev, "host": socket.gethostname(), "pid": str(os.getpid())}


@functools.lru_cache(maxsize=1)
def cached_identity() -> tuple[tuple[str, str], ...]:
    """code_identity() once per process (what every task on a worker compares with the campaign's)."""
    return tuple(sorted(code_identity().items()))


def check_same_code(expected: dict[str, str]) -> None:
    """In a task: refuse to run on a worker whose code differs from the campaign's (a worker that
    joined after the start-up check), naming it."""
    mine = dict(cached_identity())
    for key in ("version", "revision"):
        if mine[key] != expected[key]:
            raise ClusterError(
                f"worker {mine['host']} pid {mine['pid']} runs snorkel-hil {key} {mine[key]!r}, "
                f"the campaign {expected[key]!r}: install the same code on every worker"
            )


def worker_identity() -> dict[str, str]:
    """code_identity() as a worker computes it (pickled by reference: runs the worker's own code)."""
    return code_identity()


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_address(address: str) -> str:
    """The scheme of a usable scheduler address; ClusterError for an unsafe or malformed one."""
    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    if parts.scheme not in ("tcp", "tls") or not parts.hostname or parts.port is None:
        raise ClusterError(f"--scheduler: expected tcp://HOST:PORT or tls://HOST:PORT, got {address!r}")
    if parts.scheme == "tcp" and not _is_loopback(parts.hostname):
        raise ClusterError(
            f"--scheduler {address}: plain tcp:// carries pickles anyone on the network could send; "
            "allowed only on loopback. Use tls:// with the bench CA's certificates (docs/campaigns.md)"
        )
    return parts.scheme


def tls_security(secrets_dir: str | Path | None = None):
    """distributed.Security for tls://: the bench CA, and the cluster's own certificate
    (drivers.link.security.ensure_cluster_certificate, never the vehicle's) as this client's."""
    from distributed.security import Security

    from drivers.link.security import ensure_cluster_certificate

    c = ensure_cluster_certificate(secrets_dir)
    return Security(
        tls_ca_file=str(c.ca_cert), tls_client_cert=str(c.cert), tls_client_key=str(c.key), require_encryption=True
    )


def tls_flags(secrets_dir: str | Path | None = None) -> list[str]:
    """The `dask scheduler` / `dask worker` options of a tls:// cluster: the bench CA and the
    cluster's certificate (issued on first use)."""
    from drivers.link.security import ensure_cluster_certificate

    c = ensure_cluster_certificate(secrets_dir)
    return ["--tls-ca-file", str(c.ca_cert), "--tls-cert", str(c.cert), "--tls-key", str(c.key)]


def main(argv: list[str] | None = None) -> int:
    """`python -m hil.campaign.cluster [--secrets DIR]`: print tls_flags() (docs/campaigns.md)."""
    import argparse
    import shlex

    p = argparse.ArgumentParser(prog="python -m hil.campaign.cluster", description=main.__doc__)
    p.add_argument("--secrets", default=None, metavar="DIR", help="secrets folder (default: secrets/ of the checkout)")
    a = p.parse_args(argv)
    try:
        print(shlex.join(tls_flags(a.secrets)))
    except SnorkelError as err:
        print(f"hil.campaign.cluster: error: {err}", file=sys.stderr)
        return 1
    return 0


@dataclass
class Cluster:
    client: object
    scheduler: str  # address, or "embedded"
    workers: int
    code: dict[str, str]  # the campaign's code_identity(), which every task checks again


def verify_workers(client, mine: dict[str, str]) -> int:
    """Refuse workers that run other code than `mine`; the number of workers."""
    theirs = client.run(worker_identity)
    if not theirs:
        raise ClusterError("the scheduler has no workers")
    for addr, ident in sorted(theirs.items()):
        for key in ("version", "revision"):
            if ident[key] != mine[key]:
                raise ClusterError(
                    f"worker {addr} (host {ident['host']}, pid {ident['pid']}) runs snorkel-hil "
                    f"{key} {ident[key]!r}, this campaign {mine[key]!r}: install the same code on every worker"
                )
    return len(theirs)


#: Seconds a worker's run thread may hold the GIL before it must hand it over (Python's default
#: is 0.005): the worker's event loop (heartbeats, results) waits up to this long instead of
#: interrupting a run every 5 ms.
WORKER_SWITCH_INTERVAL_S = 0.05


def load_for_runs() -> None:
    """Import what every run needs and load the compiled kernels from numba's cache (~0.4 s):
    what the forkserver does once (hil/campaign/forkserver_preload.py) and every worker's warm-up
    again (instant on a worker forked from a loaded server)."""
    import hil.campaign.case  # noqa: F401 -- run_case, the task
    import hil.runner  # noqa: F401 -- Bench, run_inproc and all they import
    from hil import config as C
    from hil.kernel import warm_up

    C.load_vehicle(), C.load_controllers()
    warm_up()


def _warm() -> None:
    """Load what every run needs once per worker (load_for_runs): part of start-up, not of the
    first run.  Then tune the worker for runs: freeze the ~150 000 objects alive after start-up
    (Dask, numba, the configs) out of the cyclic GC, which would otherwise walk them all at each
    full collection a run's allocations set off, and lengthen the GIL switch interval
    (WORKER_SWITCH_INTERVAL_S).  Measured in docs/campaigns.md ("Per-run overhead")."""
    import gc

    load_for_runs()
    gc.collect()
    gc.freeze()
    sys.setswitchinterval(WORKER_SWITCH_INTERVAL_S)


#: What the forkserver imports before the first worker forks from it: Dask's worker, and the
#: bench with its compiled kernels loaded (hil/campaign/forkserver_preload.py).
FORKSERVER_PRELOAD = ("distributed", "hil.campaign.forkserver_preload")


def start_forkserver() -> None:
    """Start, once per process, the forkserver the embedded cluster's workers fork from (Dask's
    `multiprocessing-method: forkserver`), preloaded with FORKSERVER_PRELOAD. A worker spawned
    afresh imports Dask, the bench and numba's kernels on its own: ~1.5 s for a cluster here,
    paid again by every cluster this process opens and by every restart of a stuck worker. A
    fork of the preloaded server starts in ~0.1 s; the server's own loading (~1.3 s of one core)
    is paid once per process, and runs in the background from this call on: a command calls it
    early, so that the loading overlaps its own imports. Dask sets a preload list of its own the
    first time it asks for the context (distributed.utils.get_mp_context); by then this server
    is running, so that list would only apply to a server started again after this one died.
    A forked worker starts in the working directory and environment this process had when the
    server started (a spawned one took them when it was spawned); the server lives as long as
    this process."""
    import multiprocessing
    import multiprocessing.forkserver

    multiprocessing.get_context("forkserver").set_forkserver_preload(list(FORKSERVER_PRELOAD))
    multiprocessing.forkserver.ensure_running()


@contextlib.contextmanager
def open_cluster(
    scheduler: str | None = None,
    workers: int | None = None,
    secrets_dir: str | Path | None = None,
    wait_s: float = 60.0,
) -> Iterator[Cluster]:
    """A verified Dask client; an embedded cluster is started here and ended on exit."""
    import dask
    from distributed import Client, LocalCluster

    # a loaded machine (runs on every core) delays the event loop's ticks: warn at 30 s, not 3 s.
    # Dask's statistical profiler samples every worker thread's stack each 10 ms under the GIL;
    # a run is pure Python, so that costs it measurably: off (the embedded workers get this
    # config through their nanny; external workers: DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False)
    # Fewer periodic wake-ups of every process's event loop, each of which takes the GIL from the
    # run computing in the worker's thread: the event-loop tick monitor (20 ms -> 500 ms), the
    # system monitor (500 ms -> 2 s) and the memory monitor (100 ms -> 1 s; it still pauses or
    # restarts a worker over its limit, a second later)
    tuned = {
        "distributed.admin.tick.limit": "30s",
        "distributed.admin.tick.interval": "500ms",
        "distributed.admin.system-monitor.interval": "2s",
        "distributed.worker.memory.monitor-interval": "1s",
        "distributed.worker.profile.enabled": False,
        "distributed.worker.multiprocessing-method": "forkserver",  # start_forkserver
    }
    with dask.config.set(tuned):
        if scheduler is None:
            n = workers or os.cpu_count() or 1
            if n < 1:
                raise ClusterError(f"--workers: expected >= 1, got {n}")
            start_forkserver()
            # dashboard off; the scheduler's remaining HTTP routes (health, metrics) on a random
            # loopback port rather than Dask's default 8787
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                scheduler_port=0,
                dashboard_address="127.0.0.1:0",
                worker_dashboard_address=None,
                scheduler_kwargs={"dashboard": False},
                silence_logs=40,
            )
            try:
                with Client(cluster) as client:
                    code = code_identity()
                    verify_workers(client, code)
                    client.run(_warm)
                    yield Cluster(client, "embedded", n, code)
            finally:
                cluster.close()
            return
        scheme = check_address(scheduler)
        security = tls_security(secrets_dir) if scheme == "tls" else None
        try:
            client = Client(scheduler, security=security, timeout=min(wait_s, 10.0))
        except (OSError, TimeoutError) as err:
            raise ClusterError(f"--scheduler {scheduler}: cannot connect ({err})") from err
        try:
            if workers:
                client.wait_for_workers(workers, timeout=wait_s)
            code = code_identity()
            n = verify_workers(client, code)
            client.run(_warm)
            yield Cluster(client, scheduler, n, code)
        finally:
            client.close()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
