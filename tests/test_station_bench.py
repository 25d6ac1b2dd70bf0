"""The operator station (Textual Pilot) against a real bench: `snorkel-hil world`, `vehicle` and `tether`
processes on the udp bus in a private network namespace (tests/scripts/station_bench_session.py does the
session and reports JSON).  What the vehicle published decides every check."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import pytest
from netns_session import run_session

HERE = Path(__file__).resolve().parent

pytestmark = pytest.mark.timeout(240)


def run_bench_session() -> dict:
    return run_session(HERE / "scripts" / "station_bench_session.py", timeout_s=200)


@pytest.mark.skipif(shutil.which("unshare") is None, reason="needs unshare (util-linux) for a private namespace")
def test_station_against_world_vehicle_tether_processes() -> None:
    out = run_bench_session()
    print(
        json.dumps(
            {
                k: out.get(k)
                for k in ("steps", "banner_after_s", "banner_timeline_s", "link_back_after_s", "rtt_ms_final")
            }
        )
    )
    assert out["ok"], (
        out.get("error", "") + "\n" + out.get("traceback", "") + "\n" + "\n".join(out.get("events_tail", []))
    )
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
    assert out["banner_after_s"] < 1.0, out["banner_timeline_s"]
    assert "LINK LOST" in out["banner_text"]
    assert out["mode_after_restore"][0] == "failsafe"
    assert "REJECTED" in out["arm_in_failsafe"] and out["mode_after_rejected_arm"] == "failsafe"
    assert out["mode_after_rearm_no"] == "failsafe"
    assert out["mode_final"] == ["armed", "operator re-arm"]
    assert out["rtt_ms_final"] == out["rtt_ms_final"]  # an RTT was measured (not NaN)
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


class Terminal:
    """`snorkel-hil bench` on a pseudo-terminal of the README's 160x48, read as the operator sees it
    (pyte: a VT100 screen fed with everything the TUI wrote)."""

    COLS, ROWS = 160, 48

    def __init__(self, argv: list[str], cwd: Path) -> None:
        import fcntl
        import os
        import struct
        import termios

        import pyte

        self.master, slave = os.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", self.ROWS, self.COLS, 0, 0))
        env = dict(os.environ, TERM="xterm-256color", COLUMNS=str(self.COLS), LINES=str(self.ROWS))
        env.pop("SNORKEL_NETNS", None)
        self.proc = subprocess.Popen(
            argv, stdin=slave, stdout=slave, stderr=slave, env=env, cwd=cwd, start_new_session=True
        )
        os.close(slave)
        self.screen = pyte.Screen(self.COLS, self.ROWS)
        self.stream = pyte.ByteStream(self.screen)
        self.raw = bytearray()

    def pump(self, seconds: float, until=None) -> bool:
        """Feed the app's output to the screen for ``seconds``; with ``until``, stop as soon as
        ``until(text)`` holds after a chunk (a line the app showed and scrolled away within the
        same 0.1 s is seen); returns whether it did."""
        import os
        import select
        import time

        end = time.monotonic() + seconds
        while time.monotonic() < end:
            r, _, _ = select.select([self.master], [], [], 0.05)
            if r:
                try:
                    chunk = os.read(self.master, 65536)
                except OSError:  # EIO: the terminal's last writer is gone
                    return False
                if not chunk:
                    return False
                self.raw.extend(chunk)
                self.stream.feed(chunk)
                if until is not None and until(self.text()):
                    return True
        return False

    def text(self) -> str:
        return "\n".join(self.screen.display)

    def wait(self, predicate, timeout_s: float, what: str) -> float:
        import time

        t0 = time.monotonic()
        while not predicate(self.text()):
            if time.monotonic() - t0 > timeout_s:
                raise AssertionError(f"timed out after {timeout_s}s waiting for {what}; screen:\n{self.text()}")
            assert self.proc.poll() is None, f"bench exited {self.proc.returncode}:\n{self.text()}"
            if self.pump(0.1, until=predicate):
                break
        return time.monotonic() - t0

    def press(self, keys: bytes) -> None:
        import os

        os.write(self.master, keys)

    def close(self) -> None:
        import os

        if self.proc.poll() is None:
            os.killpg(self.proc.pid, 9)
        os.close(self.master)


def node_state(text: str, node: str, node_id: int) -> str | None:
    """The state cell of ``node``'s row in the nodes table (None when the row is not on screen)."""
    for line in text.splitlines():
        cells = line.replace("│", " ").split()
        if node in cells and f"0x{node_id:02x}" in cells:
            i = cells.index(f"0x{node_id:02x}")
            return cells[i + 1] if cells[i - 1] == node else None
    return None


@pytest.mark.skipif(shutil.which("unshare") is None, reason="needs unshare (util-linux) for a private namespace")
def test_bench_tui_operator_walkthrough_on_a_terminal(tmp_path) -> None:
    """`snorkel-hil bench` with its TUI, driven as an operator would: arm, the fault dialog's default
    (silence on the first node), e-stop, quit.  On screen: every reply in the event panel, the node
    table's ok -> stale/lost -> ok; in the run's MCAP: each command and its reply under
    snorkel/<id>/station/..., the DBC's node ids, ages >= 0; after quitting: no process left."""
    import time

    from drivers.can_codec import CanCodec
    from drivers.link.loopback import unique_vehicle_id
    from drivers.logread import iter_messages
    from hil.transport.bus_run import snorkel_command

    vid = unique_vehicle_id("tui-walk")
    log = tmp_path / "bench.mcap"
    term = Terminal(
        snorkel_command()
        + ["bench", "--bus", "udp", "--scenario", "sine-yaw-demo", "--vehicle-id", vid, "--log", str(log)],
        tmp_path,
    )
    ids = {
        n: CanCodec().node_id(n)
        for n in (
            "gyro",
            "hmr3000",
            "pressure",
            "dvl",
            "thruster_port",
            "thruster_stbd",
            "thruster_vfwd",
            "thruster_vaft",
        )
    }
    seen: dict[int, str] = {}
    marks: dict[str, float] = {}

    def procs() -> None:
        seen.update({p: c for p, c in _descendants(term.proc.pid).items() if "snorkel-hil" in c or "drivers.cli" in c})

    try:
        # the DBC's ids on screen, each node ok, in one screen (a capture can fall mid-redraw)
        term.wait(
            lambda t: "DISARMED" in t and all(node_state(t, n, i) == "ok" for n, i in ids.items()),
            60,
            "the vehicle's DISARMED and its nodes, each ok under its DBC id",
        )
        procs()

        term.press(b"a")
        # the reply first, then the mode: a burst of node events may scroll the reply out of the
        # event panel's rows before the mode's telemetry arrives (seen under load: every node
        # stale -> ok at once); the mode panel keeps showing the mode
        term.wait(lambda t: "<- arm: applied" in t, 5, "the arm's reply")
        term.wait(lambda t: "ARMED " in t, 5, "ARMED")

        term.press(b"f")
        term.wait(lambda t: "Inject a fault" in t and "silence" in t, 3, "the fault dialog with its default")
        term.press(b"\r")
        term.wait(lambda t: "<- inject_fault(node=gyro, kind=silence" in t, 5, "the fault's reply")
        assert "REJECTED" not in term.text() and "NO REPLY" not in term.text(), term.text()
        marks["down_s"] = term.wait(
            lambda t: node_state(t, "gyro", ids["gyro"]) in ("stale", "lost"), 3, "gyro stale or lost"
        )
        marks["back_s"] = term.wait(lambda t: node_state(t, "gyro", ids["gyro"]) == "ok", 10, "gyro ok again")

        term.press(b"x")
        term.wait(lambda t: "<- emergency_stop: applied" in t, 5, "the e-stop's reply")
        term.wait(lambda t: "DISARMED  emergency stop" in t, 5, "DISARMED by the e-stop")
        procs()
        names = sorted(c.split("snorkel-hil", 1)[-1].split()[0] for c in seen.values() if "snorkel-hil" in c)
        assert {"tether", "world", "vehicle"} <= set(names), seen

        term.press(b"q")
        t_quit = time.monotonic()
        while term.proc.poll() is None and time.monotonic() - t_quit < 30:
            term.pump(0.2)
        assert term.proc.poll() is not None, f"bench still running {time.monotonic() - t_quit:.0f}s after q"
        term.pump(0.5)
    finally:
        term.close()
    left = {p: c for p, c in seen.items() if _alive(p, c)}
    print(
        f"bench exit {term.proc.returncode}; gyro down after {marks.get('down_s', -1):.2f} s, back after "
        f"{marks.get('back_s', -1):.2f} s; started {sorted(names)}; left over {left}"
    )
    assert not left, f"processes left after quitting the TUI: {left}"
    assert term.proc.returncode == 0, bytes(term.raw[-2000:]).decode(errors="replace")

    cmds, replies, events, bad_nodes, nodes_seen = [], [], [], [], 0
    for m in iter_messages(log):
        kind = m.topic.removeprefix(f"snorkel/{vid}/")
        if kind == "station/cmd":
            cmds.append(m.message)
        elif kind == "station/reply":
            replies.append(m.message)
        elif kind == "events":
            events.append(m.message.text)
        elif kind == "nodes":
            nodes_seen += 1
            bad_nodes += [
                (n.name, n.node_id, n.heartbeat_age_s)
                for n in m.message.nodes
                if n.node_id != ids[n.name] or n.heartbeat_age_s < 0
            ]
    assert [c.WhichOneof("kind") for c in cmds] == ["arm", "inject_fault", "emergency_stop"], cmds
    assert [r.id for r in replies] == [c.id for c in cmds] and all(r.applied for r in replies), replies
    assert any("inject_fault silence on gyro: applied" in e for e in events), events
    assert nodes_seen > 50 and not bad_nodes, bad_nodes[:5]
