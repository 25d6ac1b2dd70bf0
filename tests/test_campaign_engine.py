"""The campaign engine on Dask: identical metrics to the bit in every set-up, --resume after a
SIGKILL, failed cases recorded (never lost), junit.xml valid against the JUnit XSD, unsafe
schedulers and workers with other code refused. Tiny campaigns of 20 s runs."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.campaign import cluster as K
from hil.campaign.engine import TASK_TARGET_S, ChunkSizer, RunTimedOut, _map, run_campaign, run_cases
from hil.campaign.spec import load_campaign
from hil.errors import SnorkelError

SHORT = Path(__file__).resolve().parents[1] / "configs" / "campaigns" / "scenarios" / "square-yaw-20s.toml"
XSD = Path(__file__).parent / "data" / "junit.xsd"
BIN = Path(sys.executable).parent
METRIC_COLS = [
    f"{d}.{m}"
    for d in ("surge", "heave", "yaw")
    for m in (
        "position_error",
        "velocity_error",
        "effort",
        "saturated_fraction",
        "position_error_rms",
        "velocity_error_rms",
    )
]


def _campaign(tmp_path, name="tiny", seeds="[1, 2]", extra="", scenario=SHORT, controllers='["pi", "afsm"]'):
    p = tmp_path / f"{name}.toml"
    p.write_text(
        f'name = "{name}"\nscenarios = ["{scenario}"]\ncontrollers = {controllers}\nseeds = {seeds}\n'
        f'plants = ["tank"]\n{extra}'
    )
    return p


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _end(p: subprocess.Popen) -> None:
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGTERM)
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(10)


@contextlib.contextmanager
def external_cluster(tmp_path: Path, protocol: str = "tcp", tls: list[str] | None = None, env: dict | None = None):
    """A `dask scheduler` and one `dask worker` (1 thread) started on 127.0.0.1 by the test, no
    dashboard; yields the scheduler's address and ends both, whatever happens."""
    port = _free_port()
    tls = tls or []
    quiet = dict(cwd=tmp_path, env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    no_dash = ["--no-dashboard", "--dashboard-address", "127.0.0.1:0"]
    address = f"{protocol}://127.0.0.1:{port}"
    sched = subprocess.Popen(
        [str(BIN / "dask"), "scheduler", "--protocol", protocol, "--host", "127.0.0.1", "--port", str(port),
         *no_dash, "--no-show", *tls],
        **quiet,
    )  # fmt: skip
    worker = None
    try:
        worker = subprocess.Popen(
            [str(BIN / "dask"), "worker", address, "--host", "127.0.0.1", "--nworkers", "1", "--nthreads", "1",
             *no_dash, "--local-directory", str(tmp_path / "dask-worker"), *tls],
            **quiet,
        )  # fmt: skip
        yield address
    finally:
        for p in (worker, sched):
            if p is not None:
                _end(p)


def _metrics(rows):
    return {r["case_id"]: tuple(r[k] for k in METRIC_COLS) for r in rows}


def test_metrics_identical_to_the_bit_embedded_external_and_one_process(tmp_path):
    cases = list(load_campaign(str(_campaign(tmp_path))).cases)
    one = run_cases(cases, workers=0)
    embedded = run_cases(cases, workers=2)
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "True"}
    with external_cluster(tmp_path, env=env) as address, K.open_cluster(address, workers=1, wait_s=60) as c:
        assert c.workers == 1
        external = run_cases(cases, cluster=c)
    assert all(r["error"] is None for r in one + embedded + external)
    assert len({r["worker"] for r in external}) == 1 and external[0]["worker"] != one[0]["worker"]
    assert _metrics(one) == _metrics(embedded) == _metrics(external)  # exact float equality
    assert len(_metrics(one)) == 4 and all(
        v[METRIC_COLS.index("yaw.velocity_error")] > 0 for v in _metrics(one).values()
    )


def _journal_lines(out: Path) -> int:
    j = out / "journal.jsonl"
    return j.read_bytes().count(b"\n") if j.exists() else 0


def test_resume_after_sigkill_completes_with_no_duplicate_and_no_missing_row(tmp_path):
    path = _campaign(tmp_path, "killed", seeds="{ from = 1, count = 6 }")  # 12 cases
    out = tmp_path / "out"
    cmd = [str(BIN / "snorkel-hil"), "campaign", str(path), "--workers", "1", "--out", str(out), "--json"]
    p = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while _journal_lines(out) < 3 and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert p.poll() is None, "campaign ended before it could be killed"
        os.killpg(p.pid, signal.SIGKILL)  # the campaign, its scheduler and its worker, mid-run
        p.wait(10)
    finally:
        _end(p)
    before = _journal_lines(out)
    assert 3 <= before < 12
    assert not (out / "summary.json").exists()
    r = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert set(summary) == {
        "campaign",
        "cases",
        "done",
        "resumed",
        "failed",
        "wall_s",
        "workers",
        "scheduler",
        "findings",
        "checks",
    }
    assert summary["cases"] == summary["done"] == 12 and summary["failed"] == 0
    assert summary["resumed"] >= before
    rows = pq.read_table(out / "results.parquet").to_pylist()
    ids = [row["case_id"] for row in rows]
    assert sorted(ids) == sorted(c.case_id for c in load_campaign(str(path)).cases)
    assert len(ids) == len(set(ids)) == 12
    # a second --resume runs nothing and changes nothing
    again = json.loads(
        subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=120, check=True).stdout
    )
    assert again["resumed"] == 12 and pq.read_table(out / "results.parquet").num_rows == 12


def _validate_junit(path: Path) -> None:
    import xmlschema

    xmlschema.XMLSchema(str(XSD)).validate(str(path))


def _with_second_scenario(tmp_path, name: str, extra: str, seeds: str):
    """A campaign of SHORT and a copy of it named `name` (which the test then breaks), pi."""
    second = tmp_path / f"{name}.toml"
    second.write_text(SHORT.read_text().replace('name = "square-yaw-20s"', f'name = "{name}"'))
    path = tmp_path / f"{name}-campaign.toml"
    path.write_text(f'name = "c"\nscenarios = ["{SHORT}", "{second}"]\ncontrollers = ["pi"]\nseeds = {seeds}\n{extra}')
    return load_campaign(str(path)), second


def test_raising_case_is_failed_with_its_message_in_parquet_and_junit(tmp_path):
    import xml.etree.ElementTree as ET

    campaign, broken = _with_second_scenario(
        tmp_path, "broken", '[[check]]\nmetric = "yaw.velocity_error"\nmax = 0.02\n', seeds="[1]"
    )
    broken.write_text(
        broken.read_text().replace("duration_s = 20.0", "duration_s = -3.0")
    )  # goes bad after the campaign was loaded: the run raises
    res = run_campaign(campaign, tmp_path / "out", workers=1)
    assert not res.ok
    assert res.summary["failed"] == 1 and res.summary["done"] == 2
    assert res.summary["checks"] == {"passed": 1, "failed": 1}
    rows = {r["scenario"]: r for r in pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()}
    bad = rows[str(broken)]
    assert bad["error"].startswith("ConfigError: ") and str(broken) in bad["error"] and "duration_s" in bad["error"]
    assert rows[str(SHORT)]["error"] is None
    junit = tmp_path / "out" / "junit.xml"
    _validate_junit(junit)
    errors = ET.parse(junit).getroot().findall(".//testcase/error")
    assert len(errors) == 1 and errors[0].get("type") == "ConfigError" and "duration_s" in errors[0].get("message")
    failures = ET.parse(junit).getroot().findall(".//testcase/failure")
    assert len(failures) == 1 and "run failed" in failures[0].get("message")


def test_timeout_and_failed_check_are_failures_with_the_mcap_of_each_failing_case(tmp_path):
    import xml.etree.ElementTree as ET

    path = _campaign(tmp_path, "strict", seeds="[1]", extra='[[check]]\nmetric = "yaw.velocity_error"\nmax = 1e-9\n')
    res = run_campaign(load_campaign(str(path)), tmp_path / "a", workers=0)
    assert not res.ok and res.summary["checks"] == {"passed": 0, "failed": 2} and res.summary["failed"] == 0
    logs = sorted((tmp_path / "a" / "failing").glob("*.mcap"))
    assert len(logs) == 2 and all(p.read_bytes()[:8] == b"\x89MCAP0\r\n" for p in logs)
    _validate_junit(tmp_path / "a" / "junit.xml")
    assert len(ET.parse(tmp_path / "a" / "junit.xml").getroot().findall(".//testcase/failure")) == 2

    slow = _campaign(tmp_path, "slow", seeds="[1]", controllers='["pi"]', extra="timeout_s = 1e-6\n")
    res = run_campaign(load_campaign(str(slow)), tmp_path / "b", workers=0)
    row = res.rows[0]
    assert row["error"].startswith("CaseTimeout: ") and "timeout_s" in row["error"]
    assert res.summary["failed"] == 1 and not res.ok
    assert len(list((tmp_path / "b" / "failing").glob("*.mcap"))) == 1  # the partial log up to the timeout


def test_out_folder_of_another_campaign_is_not_resumed(tmp_path):
    run_campaign(
        load_campaign(str(_campaign(tmp_path, "one", seeds="[1]", controllers='["pi"]'))), tmp_path / "o", workers=0
    )
    other = load_campaign(str(_campaign(tmp_path, "one", seeds="[2]", controllers='["pi"]')))
    with pytest.raises(SnorkelError, match="other cases or keys"):
        run_campaign(other, tmp_path / "o", workers=0, resume=True)
    with pytest.raises(SnorkelError, match="pass --resume"):
        run_campaign(other, tmp_path / "o", workers=0)


@pytest.mark.parametrize("address", ["tcp://10.1.2.3:8786", "tcp://example.org:8786", "0.0.0.0:8786"])
def test_plain_tcp_is_refused_off_loopback(address):
    with pytest.raises(K.ClusterError, match="allowed only on loopback"):
        K.check_address(address)


def test_loopback_tcp_and_any_tls_address_are_accepted_and_junk_is_named():
    assert K.check_address("tcp://127.0.0.1:8786") == "tcp"
    assert K.check_address("tls://10.1.2.3:8786") == "tls"
    with pytest.raises(K.ClusterError, match="expected tcp://HOST:PORT"):
        K.check_address("ucx://127.0.0.1")


def test_worker_running_other_code_is_refused_by_name(monkeypatch):
    real = K.code_identity()
    monkeypatch.setattr(K, "code_identity", lambda: {**real, "revision": "0" * 40})  # this process only
    with pytest.raises(K.ClusterError, match=r"worker tcp://127\.0\.0\.1:\d+ .* revision"):
        with K.open_cluster(None, workers=1):
            pass


def test_embedded_cluster_listens_on_loopback_only():
    with K.open_cluster(None, workers=1) as c:
        pids = {os.getpid(), *c.client.run(os.getpid).values()}
        ss = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True, check=True).stdout
    mine = [line.split() for line in ss.splitlines() if any(f"pid={p}," in line for p in pids)]
    assert len(mine) >= 3  # scheduler comm, its HTTP routes, the worker (and its nanny)
    assert all(fields[3].startswith("127.0.0.1:") for fields in mine), mine
    assert not any(fields[3] == "127.0.0.1:8787" for fields in mine)  # no default dashboard port


def _gc_and_switch():
    import gc

    return gc.get_freeze_count(), sys.getswitchinterval()


def test_embedded_workers_are_tuned_for_runs_after_their_warm_up():
    """docs/campaigns.md "Per-run overhead": start-up's objects out of the cyclic GC, a longer GIL
    switch interval on the worker (not in the client's process)."""
    with K.open_cluster(None, workers=1) as c:
        [(frozen, interval)] = c.client.run(_gc_and_switch).values()
    assert frozen > 50_000  # Dask, numba and the configs: ~150 000 here
    assert interval == pytest.approx(K.WORKER_SWITCH_INTERVAL_S)
    assert sys.getswitchinterval() == pytest.approx(0.005)  # the client keeps Python's default


def _origin():
    import os
    import sys

    return os.getppid(), "hil.campaign.forkserver_preload" in sys.modules, "hil.kernel.plant_rk4" in sys.modules


def test_embedded_workers_fork_from_one_preloaded_forkserver_for_every_cluster_of_a_process():
    """docs/campaigns.md "Workers fork from a preloaded forkserver": every worker of every
    embedded cluster this process opens is a child of the same server (not of this process, which
    hosts the nannies) and holds the preload module, which nothing but the server imports."""
    import os

    parents = set()
    for n in (1, 2):
        with K.open_cluster(None, workers=n) as c:
            origin = list(c.client.run(_origin).values())
        assert len(origin) == n
        for ppid, preloaded, kernels in origin:
            assert ppid != os.getpid()
            assert preloaded and kernels
            parents.add(ppid)
    assert len(parents) == 1  # one server: the second cluster forked from the one the first loaded


def test_tls_cluster_with_its_own_certificate_from_the_bench_ca_runs_cases(tmp_path):
    """The docs' how-to: `python -m hil.campaign.cluster --secrets DIR` prints the TLS options of
    `dask scheduler` and `dask worker`; the cluster's certificate is its own (not the vehicle's),
    issued by the bench CA; the campaign connects with the same CA and certificate."""
    import shlex

    from cryptography import x509

    from drivers.link.security import CLUSTER_NAME, ensure_bench_secrets

    secrets = tmp_path / "secrets"
    out = subprocess.run(
        [sys.executable, "-m", "hil.campaign.cluster", "--secrets", str(secrets)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout
    tls = shlex.split(out)
    flags = dict(zip(tls[::2], tls[1::2]))
    s = ensure_bench_secrets(secrets)
    assert flags["--tls-ca-file"] == str(s.ca_cert) and flags["--tls-cert"] not in (str(s.vehicle_cert),)
    cert = x509.load_pem_x509_certificate(Path(flags["--tls-cert"]).read_bytes())
    assert cert.subject.rfc4514_string() == f"CN={CLUSTER_NAME}"
    cert.verify_directly_issued_by(x509.load_pem_x509_certificate(s.ca_cert.read_bytes()))
    assert Path(flags["--tls-key"]).stat().st_mode & 0o077 == 0
    with (
        external_cluster(tmp_path, "tls", tls) as address,
        K.open_cluster(address, workers=1, secrets_dir=secrets) as c,
    ):
        addrs = list(c.client.scheduler_info()["workers"])
        rows = run_cases(
            list(load_campaign(str(_campaign(tmp_path, seeds="[1]", controllers='["pi"]'))).cases), cluster=c
        )
    assert addrs and all(a.startswith("tls://127.0.0.1:") for a in addrs)
    assert rows[0]["error"] is None and rows[0]["yaw.velocity_error"] > 0


@pytest.mark.hil
def test_ci_smoke_lockstep_cases_on_workers_match_inproc(tmp_path):
    """ci-smoke's lockstep cases run on the workers as `run --transport lockstep` processes, each in
    its own network namespace and bus port (needs root), and give the in-process metrics."""
    from dataclasses import replace

    campaign = load_campaign("ci-smoke")
    res = run_campaign(campaign, tmp_path / "smoke", workers=2)
    assert res.ok, res.summary
    assert res.summary["checks"]["passed"] == len(campaign.cases) * len(campaign.spec.check)
    inproc = run_cases([replace(c, transport="inproc") for c in campaign.cases], workers=0)
    for bus, ref in zip(res.rows, inproc):
        assert bus["bus_frames"] > 0
        for k in METRIC_COLS:
            assert bus[k] == pytest.approx(ref[k], abs=1e-9, rel=0), (bus["case_id"], k)


def test_cli_exit_1_on_a_failed_check_and_2_with_one_line_on_a_bad_file(tmp_path):
    path = _campaign(
        tmp_path, "cli", seeds="[1]", controllers='["pi"]', extra='[[check]]\nmetric = "yaw.effort"\nmax = 1e-9\n'
    )
    cmd = [str(BIN / "snorkel-hil"), "campaign", str(path), "--workers", "0", "--out", str(tmp_path / "o"), "--json"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 1, r.stderr
    assert json.loads(r.stdout)["checks"] == {"passed": 0, "failed": 1}
    path.write_text(path.read_text().replace("max = 1e-9", 'max = "low"'))
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stdout == ""
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("snorkel-hil campaign: error:")]
    assert len(errors) == 1 and r.stderr.splitlines()[0].startswith("usage: "), r.stderr  # argparse's form
    assert str(path) in errors[0] and "check" in errors[0] and "max" in errors[0]


def test_every_task_checks_its_worker_runs_the_campaigns_code(tmp_path):
    """A worker that joined after the start-up check and runs other code fails its cases, named."""
    from dataclasses import replace

    cases = list(load_campaign(str(_campaign(tmp_path, seeds="[1]", controllers='["pi"]'))).cases)
    with K.open_cluster(None, workers=1) as c:
        assert run_cases(cases, cluster=c)[0]["error"] is None
        rows = run_cases(cases, cluster=replace(c, code={**c.code, "revision": "f" * 40}))
    assert rows[0]["error"].startswith("ClusterError: worker ") and "revision" in rows[0]["error"]
    assert f"pid {rows[0]['worker'].rsplit(':', 1)[1]}" in rows[0]["error"]


def test_hanging_run_times_out_as_a_failed_case_and_the_campaign_goes_on(tmp_path):
    import xml.etree.ElementTree as ET

    campaign, hang = _with_second_scenario(tmp_path, "hang", "timeout_s = 1.0\n", seeds="[1, 2]")
    hang.unlink()
    os.mkfifo(hang)  # the run's open() of its scenario blocks for good: a real hang, no check can fire
    res = run_campaign(campaign, tmp_path / "out", workers=1)
    rows = {r["case_id"]: r for r in pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()}
    assert len(rows) == 4 and res.summary["failed"] == 2 and not res.ok
    hung = [r for r in rows.values() if r["scenario"] == str(hang)]
    assert all(r["error"].startswith("RunTimedOut: timed out after 3.1 s") for r in hung), hung
    assert all("worker was restarted" in r["error"] for r in hung)
    fine = [r for r in rows.values() if r["scenario"] == str(SHORT)]
    assert len(fine) == 2 and all(r["error"] is None and r["yaw.velocity_error"] > 0 for r in fine)
    junit = tmp_path / "out" / "junit.xml"
    _validate_junit(junit)
    errors = ET.parse(junit).getroot().findall(".//testcase/error")
    assert len(errors) == 2 and all("timed out after 3.1 s" in e.get("message") for e in errors)
    assert not (tmp_path / "out" / "failing").exists()  # a hung run is not run again for its log


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 0), (signal.SIGINT, 130)], ids=["sigterm", "ctrl-c"])
def test_sigterm_or_ctrl_c_writes_summary_junit_and_report_of_the_runs_done_and_resume_completes(tmp_path, sig, code):
    path = _campaign(tmp_path, "stopped", seeds="{ from = 1, count = 6 }")  # 12 cases
    out = tmp_path / "out"
    cmd = [str(BIN / "snorkel-hil"), "campaign", str(path), "--workers", "1", "--out", str(out), "--json"]
    p = subprocess.Popen(
        cmd,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # as a terminal starts it: SIGINT not ignored even when this pytest runs as a background job
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 120
        while _journal_lines(out) < 3 and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert p.poll() is None, "campaign ended before it could be stopped"
        p.send_signal(sig)  # the campaign process only, as a service manager (or a terminal's Ctrl-C) does
        stdout, stderr = p.communicate(timeout=60)
    finally:
        _end(p)
    assert p.returncode == code, stderr  # SIGTERM is a requested stop, Ctrl-C 130 (README exit codes)
    printed = json.loads(stdout)
    summary = json.loads((out / "summary.json").read_text())
    assert printed["incomplete"] is True and summary["incomplete"] is True and summary["ok"] is False
    assert 3 <= summary["done"] < 12 and summary["failed"] == 0
    assert pq.read_table(out / "results.parquet").num_rows == summary["done"]
    assert "INCOMPLETE" in (out / "report.md").read_text()
    _validate_junit(out / "junit.xml")
    assert (out / "junit.xml").read_text().count('message="not run: the campaign was interrupted') == 12 - summary[
        "done"
    ]
    r = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    done = json.loads(r.stdout)
    assert done["done"] == 12 and done["resumed"] == summary["done"] and "incomplete" not in done
    assert json.loads((out / "summary.json").read_text())["incomplete"] is False
    assert pq.read_table(out / "results.parquet").num_rows == 12


# ------------------------------------------------------------ short runs, several to a task


@given(
    workers=st.integers(1, 8),
    n=st.integers(1, 500),
    per_item_s=st.floats(1e-4, 5.0),
)
def test_chunk_sizes_cover_every_item_once_fill_the_target_and_leave_the_tail_balanced(workers, n, per_item_s):
    sizer = ChunkSizer(workers)
    assert sizer.size(n) == 1  # nothing measured yet
    remaining, sizes = n, []
    while remaining:
        k = sizer.size(remaining)
        assert 1 <= k <= remaining
        assert k == 1 or k * per_item_s <= TASK_TARGET_S + 1e-9  # no task over the target unless one item is
        assert k == 1 or k <= remaining // (2 * workers)  # two tasks per worker left for the rest
        sizes.append(k)
        sizer.observe(k, k * per_item_s)
        remaining -= k
    assert sum(sizes) == n
    if per_item_s >= TASK_TARGET_S:
        assert set(sizes) == {1}  # a run as long as the target is a task of its own


def _sleepy_double(x: int, hang_on: int) -> int:
    """A 20 ms item; item `hang_on` blocks for good (a stuck C call would, too)."""
    time.sleep(3600 if x == hang_on else 0.02)
    return 2 * x


def test_short_items_go_several_to_a_task_and_a_hang_inside_one_is_named_alone_while_the_rest_complete():
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import tests/
    try:
        got: dict[int, list] = {}
        n, hang_on = 40, 30
        with K.open_cluster(None, workers=1) as c:
            stats = _map(
                c, _sleepy_double, list(range(n)), lambda i, r: got.setdefault(i, []).append(r), hang_on,
                deadlines_s=[1.0] * n,
            )  # fmt: skip
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert sorted(got) == list(range(n)) and all(len(v) == 1 for v in got.values())  # each once
    assert all(got[i] == [2 * i] for i in range(n) if i != hang_on)
    (err,) = got[hang_on]
    assert isinstance(err, RunTimedOut) and str(err).startswith("timed out after 1 s (no result after ")
    assert "worker was restarted" in str(err)
    assert stats.largest_task > 1 and stats.tasks < n  # several to a task ...
    assert stats.rerun_alone > 1  # ... and the hung one's task was split to find it
