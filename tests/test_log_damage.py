"""Damaged logs: truncation at many offsets, a corrupt chunk, a real kill -9; check and recover."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from mcap_protobuf.decoder import DecoderFactory

from drivers import logread
from drivers.recorder import Recorder
from hil.errors import LogError
from hil.perf_log import bench_message_class

Sample = bench_message_class()
T0 = 1_700_000_000_000_000_000
ROOT = Path(__file__).resolve().parents[1]


def _read_all(path: Path) -> list[tuple[str, int, int]]:
    """Every message via mcap's own reader (summary + index): (topic, log_time, seq)."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(ch.topic, m.log_time, d.seq) for _, ch, m, d in reader.iter_decoded_messages(log_time_order=False)]


def _messages_in_chunks_before(path: Path, cut: int) -> int:
    """Messages in the chunks of an intact file that end at or before byte `cut` (from mcap's chunk index)."""
    data = path.read_bytes()
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    n = 0
    for ci in summary.chunk_indexes:
        if ci.chunk_start_offset + ci.chunk_length <= cut:
            body = data[ci.chunk_start_offset + 9 : ci.chunk_start_offset + ci.chunk_length]
            n += sum(isinstance(r, Message) for r in breakup_chunk(Chunk.read(ReadDataStream(io.BytesIO(body)))))
    return n


@pytest.fixture(scope="module")
def log(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("dmg") / "run.mcap"
    rec = Recorder(path, {"run": {"seed": "7"}}, chunk_size=8 * 1024)
    rec.add_attachment("configs/a.toml", b"x = 1\n")
    for i in range(4000):
        rec.write("nav" if i % 3 else "truth", Sample(seq=i, x=float(i), name="nav"), T0 + i * 1_000_000)
    rec.close()
    return path


def test_intact_file_checks_ok(log: Path) -> None:
    rep = logread.check(log)
    assert rep.ok and rep.complete and rep.message_count == 4000 and rep.problems == []
    assert rep.readable_bytes == rep.size_bytes == log.stat().st_size  # every byte, the closing magic too
    assert rep.last_good_log_time_ns == T0 + 3999 * 1_000_000
    assert rep.metadata == ["run"] and rep.attachments == ["configs/a.toml"]


@pytest.mark.parametrize("fraction", [0.0, 0.01, 0.13, 0.5, 0.77, 0.999, 1.0])
def test_truncated_file_check_and_recover(log: Path, tmp_path: Path, fraction: float) -> None:
    data = log.read_bytes()
    # cut somewhere in the data section (the summary and footer follow the last chunk)
    with open(log, "rb") as f:
        summary = make_reader(f).get_summary()
    last = summary.chunk_indexes[-1]
    data_end = last.chunk_start_offset + last.chunk_length
    cut = max(8 + 1, int(data_end * fraction) - (1 if fraction == 1.0 else 0)) if fraction else 20
    cut_path = tmp_path / "cut.mcap"
    cut_path.write_bytes(data[:cut])

    rep = logread.check(cut_path)  # never raises on damage
    assert not rep.complete and rep.problems and rep.readable_bytes <= cut == rep.size_bytes
    expected_min = _messages_in_chunks_before(log, cut)
    assert rep.message_count >= expected_min

    out = tmp_path / "rec.mcap"
    try:
        res = logread.recover(cut_path, out)
    except LogError as err:  # only when not even the header survived
        assert cut < 40, err
        return
    got = _read_all(out)  # mcap's reader reads the whole recovered file
    assert len(got) == res.messages_written == rep.message_count >= expected_min
    # what was kept is exactly the start of the original, values intact
    original = _read_all(log)[: len(got)]
    assert got == original
    assert logread.check(out).ok
    inf = logread.info(out)
    assert inf.metadata == {"run": {"seed": "7"}}
    assert [a["name"] for a in inf.attachments] == ["configs/a.toml"]


def test_every_cut_in_the_last_chunk_loses_at_most_that_chunk(log: Path, tmp_path: Path) -> None:
    data = log.read_bytes()
    with open(log, "rb") as f:
        summary = make_reader(f).get_summary()
    ci = summary.chunk_indexes[len(summary.chunk_indexes) // 2]
    for cut in range(ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length + 50, 97):
        p = tmp_path / f"c{cut}.mcap"
        p.write_bytes(data[:cut])
        assert logread.check(p).message_count >= _messages_in_chunks_before(log, cut)


def test_corrupt_chunk_is_skipped(log: Path, tmp_path: Path) -> None:
    data = bytearray(log.read_bytes())
    with open(log, "rb") as f:
        summary = make_reader(f).get_summary()
    ci = summary.chunk_indexes[2]
    mid = ci.chunk_start_offset + ci.chunk_length // 2
    data[mid : mid + 16] = b"\xff" * 16
    p = tmp_path / "bad.mcap"
    p.write_bytes(bytes(data))
    rep = logread.check(p)
    assert rep.chunks_damaged == 1 and any("damaged chunk" in x for x in rep.problems)
    out = tmp_path / "fixed.mcap"
    res = logread.recover(p, out)
    assert 0 < res.messages_written < 4000
    assert len(_read_all(out)) == res.messages_written


def test_not_mcap_gives_log_error(log: Path, tmp_path: Path) -> None:
    p = tmp_path / "notes.mcap"
    p.write_text("hello")
    for fn in (logread.check, logread.info):
        with pytest.raises(LogError, match="notes.mcap: not an MCAP file"):
            fn(p)
    with pytest.raises(LogError, match="missing.mcap: no such file"):
        logread.check(tmp_path / "missing.mcap")
    with pytest.raises(LogError, match="overwrite its input"):
        logread.recover(log, log)
    assert logread.check(log).ok


CHILD = textwrap.dedent(
    """
    import sys, time
    sys.path.insert(0, {root!r})
    from drivers.recorder import Recorder, RecorderQueue
    from hil.perf_log import bench_message_class
    Sample = bench_message_class()
    q = RecorderQueue(Recorder({path!r}, {{"run": {{"seed": "1"}}}}))
    print("ready", flush=True)
    i = 0
    t_next = time.monotonic()
    while True:  # ~1 kHz until killed
        q.put("nav", Sample(seq=i, stamp_ns=time.time_ns()), time.time_ns())
        i += 1
        t_next += 0.001
        d = t_next - time.monotonic()
        if d > 0:
            time.sleep(d)
    """
)


def test_kill_9_loses_at_most_the_last_second(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD.format(root=str(ROOT), path=str(path))], stdout=subprocess.PIPE, text=True
    )
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == "ready"
        t_start = time.time_ns()
        time.sleep(3.0)
        t_kill = time.time_ns()
        os.kill(child.pid, signal.SIGKILL)
    finally:
        child.wait(10)
    assert child.returncode == -signal.SIGKILL

    rep = logread.check(path)
    assert not rep.complete
    assert rep.last_good_log_time_ns is not None
    assert t_kill - rep.last_good_log_time_ns <= 1_000_000_000, (t_kill - rep.last_good_log_time_ns) / 1e9
    out = tmp_path / "recovered.mcap"
    res = logread.recover(path, out)
    got = _read_all(out)
    seqs = [s for _, _, s in got]
    assert seqs == list(range(len(seqs)))  # nothing lost before the end
    assert max(t for _, t, _ in got) >= t_kill - 1_000_000_000
    assert len(seqs) >= 0.6 * (t_kill - t_start) / 1e6 - 1000  # ~1 kHz, minus at most ~1 s
    assert res.messages_written == len(got)
    assert logread.info(out).metadata == {"run": {"seed": "1"}}
