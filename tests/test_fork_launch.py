"""hil/transport/fork_launch.py: `run`'s sides as forks of it (their results: tests/test_bus_parity.py,
lockstep = in-process exactly; their signals: tests/test_bus_rig.py)."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading

import pytest

from hil.errors import SnorkelError
from hil.transport.fork_launch import ForkedChild, process_name


def test_fork_launch_is_refused_from_a_process_with_other_threads(tmp_path) -> None:
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:  # the count the message names: this thread and ours, and any an earlier test in this worker left
        with pytest.raises(SnorkelError, match=f"with {threading.active_count()} threads"):
            ForkedChild(["world", "paper-5.1-square"], tmp_path / "world.stderr")
    finally:
        stop.set()
        t.join()
    assert not (tmp_path / "world.stderr").exists()  # nothing started


def test_a_forked_side_exits_with_its_commands_code_and_its_error_in_its_stderr_file(tmp_path) -> None:
    # in a fresh single-threaded interpreter, as `snorkel-hil run` is when it launches
    script = textwrap.dedent(
        f"""
        import sys
        from pathlib import Path
        from hil.transport.fork_launch import ForkedChild
        bad = ForkedChild(["world", "no-such-scenario"], Path({str(tmp_path / "bad.stderr")!r}))
        ok = ForkedChild(["world", "--help"], Path({str(tmp_path / "help.stderr")!r}))
        print(bad.wait(60), ok.wait(60), bad.poll(), bad.returncode)
        """
    )
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["2", "0", "2", "2"]  # usage error (README, exit codes); --help: 0
    err = (tmp_path / "bad.stderr").read_text()
    assert "snorkel-hil world: error:" in err and "no-such-scenario" in err and "Traceback" not in err
    assert (tmp_path / "help.stderr").read_text() == ""  # --help went to stdout (/dev/null), not stderr


def test_a_forked_side_goes_by_its_own_name_in_ps(tmp_path) -> None:
    # a world waiting for a vehicle that never comes (lockstep, udp, in a private namespace)
    script = tmp_path / "name.py"
    script.write_text(
        textwrap.dedent(
            f"""
            import sys, time
            from pathlib import Path
            from drivers import netns
            netns.enter_private_netns_or_reexec([], command=[sys.executable, {str(script)!r}])
            from drivers.bus import free_udp_port, udp_socket_table
            from hil.transport.fork_launch import ForkedChild
            port = free_udp_port()
            argv = ["world", "paper-5.1-square", "--bus", "udp", "--port", str(port), "--timeout", "30"]
            w = ForkedChild(argv, Path({str(tmp_path / "world.stderr")!r}))
            deadline = time.monotonic() + 20  # until the world is on the bus (its signal handlers set)
            while time.monotonic() < deadline and not any(
                r["local"].endswith(f":{{port:04X}}") for r in udp_socket_table()
            ):
                time.sleep(0.02)
            print(Path(f"/proc/{{w.pid}}/comm").read_text().strip())
            w.terminate()
            print(w.wait(10))
            """
        )
    )
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    name, rc = p.stdout.split()
    assert name == "snorkel-world" and rc == "0", (p.stdout, (tmp_path / "world.stderr").read_text())  # SIGTERM: 0


def test_process_names_fit_the_kernels_15_bytes() -> None:
    assert process_name(["vehicle", "x"]) == b"snorkel-vehicle"
    assert process_name(["node", "gyro", "x"]) == b"snorkel-node-gy"
    assert all(len(process_name([s, "depth"])) <= 15 for s in ("world", "vehicle", "node"))
