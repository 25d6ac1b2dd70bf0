"""The operator station (Textual Pilot) against a real bench: `snorkel-hil world`, `vehicle` and `tether`
processes on the udp bus in a private network namespace (tests/scripts/station_bench_session.py does the
session and reports JSON).  What the vehicle published decides every check."""
from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
SETUP = "ip link set lo up && ip route add 224.0.0.0/4 dev lo && exec env SNORKEL_NETNS=1 \"$@\""

pytestmark = pytest.mark.timeout(240)


def run_session() -> dict:
    r = subprocess.run(["unshare", "--net", "--", "sh", "-c", SETUP, "x", sys.executable,
                        str(HERE / "scripts" / "station_bench_session.py")],
                       capture_output=True, text=True, timeout=200)
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
    assert line, r.stdout[-2000:] + r.stderr[-3000:]
    return json.loads(line[0][7:])


@pytest.mark.skipif(shutil.which("unshare") is None, reason="needs unshare (util-linux) for a private namespace")
def test_station_against_world_vehicle_tether_processes() -> None:
    out = run_session()
    print(json.dumps({k: out.get(k) for k in ("steps", "banner_after_s", "link_back_after_s", "rtt_ms_final")}))
    assert out["ok"], out.get("error", "") + "\n" + out.get("traceback", "") + "\n" + "\n".join(out.get("events_tail", []))
    assert out["transport"] == "realtime-udp"
    assert out["mode_at_start"] == "disarmed"
    assert out["yaw_subtitle"] == "AFSM"
    # the preset's 10 deg/s square, as the vehicle's reference model delivers it
    assert abs(abs(out["yaw_ref_v_after"]) - math.radians(10)) < math.radians(0.5)
    assert any(abs(x) > 1e-3 for x in out["tau_applied_before_estop"])
    assert any(abs(x) > 1e-3 for x in out["thrust_before_estop"])
    # e-stop: the real vehicle disarms; the screen says so (its state, not the operator's wish)
    assert out["mode_after_estop"] == ["disarmed", "emergency stop"]
    assert "DISARMED" in out["mode_panel_after_estop"]
    assert out["thrust_after_estop"] == [0.0] * 4 and out["tau_applied_after_estop"] == [0.0] * 3
    assert out["cut"]["cut"] is True and out["restore"]["cut"] is False
    assert out["banner_after_s"] < 1.0
    assert "LINK LOST" in out["banner_text"]
    assert out["mode_after_restore"][0] == "failsafe"
    assert "REJECTED" in out["arm_in_failsafe"] and out["mode_after_rejected_arm"] == "failsafe"
    assert out["mode_after_rearm_no"] == "failsafe"
    assert out["mode_final"] == ["armed", "operator re-arm"]
    assert out["rtt_ms_final"] == out["rtt_ms_final"]   # an RTT was measured (not NaN)
    assert out["run_error"] is None
    assert all(p["exit_code"] is not None for p in out["processes"])


# ---- `snorkel-hil bench` with the TUI on a pseudo-terminal: quitting stops every process it started -----

def _children() -> dict[int, list[int]]:
    kids: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            kids.setdefault(ppid, []).append(int(d.name))
    return kids


def _descendants(pid: int) -> dict[int, str]:
    kids, out, todo = _children(), {}, [pid]
    while todo:
        for c in kids.get(todo.pop(), []):
            try:
                out[c] = (Path("/proc") / str(c) / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            todo.append(c)
    return out


def _alive(pid: int, cmdline: str) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
        now = (Path("/proc") / str(pid) / "cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return False
    return state != "Z" and now == cmdline


@pytest.mark.skipif(shutil.which("unshare") is None, reason="needs unshare (util-linux) for a private namespace")
def test_bench_tui_quits_cleanly_on_a_terminal(tmp_path) -> None:
    import fcntl
    import os
    import select
    import struct
    import termios
    import time

    from drivers.link.loopback import unique_vehicle_id
    from hil.transport.bus_run import snorkel_command

    vid = unique_vehicle_id("tui-quit")
    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 48, 160, 0, 0))
    env = dict(os.environ, TERM="xterm-256color", COLUMNS="160", LINES="48")
    env.pop("SNORKEL_NETNS", None)
    bench = subprocess.Popen(snorkel_command() + ["bench", "--bus", "udp", "--scenario", "sine-yaw-demo",
                                                  "--vehicle-id", vid, "--log", str(tmp_path / "bench.mcap")],
                             stdin=slave, stdout=slave, stderr=slave, env=env, cwd=tmp_path, start_new_session=True)
    os.close(slave)
    screen = bytearray()
    seen: dict[int, str] = {}

    def pump(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            r, _, _ = select.select([master], [], [], 0.05)
            if r:
                try:
                    chunk = os.read(master, 65536)
                except OSError:   # EIO: the terminal's last writer is gone
                    return
                if not chunk:
                    return
                screen.extend(chunk)

    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 60:
            pump(0.2)
            seen.update({p: c for p, c in _descendants(bench.pid).items() if "snorkel-hil" in c or "hil.cli" in c})
            if b"DISARMED" in screen and len(seen) >= 3:
                break
            assert bench.poll() is None, bytes(screen[-3000:]).decode(errors="replace")
        assert b"DISARMED" in screen, f"the TUI never showed the vehicle's mode; started: {seen}"
        pump(1.0)
        seen.update({p: c for p, c in _descendants(bench.pid).items() if "snorkel-hil" in c or "hil.cli" in c})
        names = sorted(c.split("snorkel-hil", 1)[-1].split()[0] for c in seen.values() if "snorkel-hil" in c)
        assert {"tether", "world", "vehicle"} <= set(names), seen
        os.write(master, b"q")
        t_quit = time.monotonic()
        while bench.poll() is None and time.monotonic() - t_quit < 30:
            pump(0.2)
        quit_s = time.monotonic() - t_quit
        assert bench.poll() is not None, f"bench still running {quit_s:.0f}s after q"
        pump(0.5)
    finally:
        if bench.poll() is None:
            os.killpg(bench.pid, 9)
        os.close(master)
    left = {p: c for p, c in seen.items() if _alive(p, c)}
    print(f"bench exit {bench.returncode} {quit_s:.2f}s after q; started {sorted(names)}; left over {left}")
    assert not left, f"processes left after quitting the TUI: {left}"
    assert bench.returncode == 0, bytes(screen[-2000:]).decode(errors="replace")
