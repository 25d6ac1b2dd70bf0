"""Recorder: round trips, metadata/attachments, time-bounded chunks, failures, queue, throughput."""

from __future__ import annotations

import errno
import io
import os
import threading
import time

import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from drivers import logread
from drivers.recorder import Recorder, RecorderQueue, RecorderState
from hil.errors import LogError
from hil.perf_log import bench_message_class, bench_recorder

Sample = bench_message_class()
T0 = 1_700_000_000_000_000_000


def _sample(i: int) -> object:
    return Sample(stamp_ns=T0 + i, seq=i, name=f"n{i % 7}", x=i * 0.5, yaw=-i * 1e-3)


def test_round_trip_bytesio_counts_values_metadata_attachments() -> None:
    buf = io.BytesIO()
    rec = Recorder(buf, {"run": {"seed": "42", "git": "abc123"}})
    rec.add_metadata("truth_profile", {"name": "heavy"})
    rec.add_attachment("configs/vehicle.toml", b"mass_kg = 11.5\n", "application/toml")
    for i in range(1000):
        rec.write("snorkel/v1/nav" if i % 2 else "snorkel/v1/truth", _sample(i), T0 + i * 1_000_000, T0 + i)
    rec.close()
    assert rec.state is RecorderState.CLOSED and rec.message_count == 1000

    buf.seek(0)
    reader = make_reader(buf, decoder_factories=[DecoderFactory()])
    got = [(ch.topic, m.log_time, m.publish_time, d.seq, d.x, d.name) for _, ch, m, d in reader.iter_decoded_messages()]
    assert len(got) == 1000
    for i, (topic, lt, pt, seq, x, name) in enumerate(got):
        assert topic == ("snorkel/v1/nav" if i % 2 else "snorkel/v1/truth")
        assert (lt, pt, seq, x, name) == (T0 + i * 1_000_000, T0 + i, i, i * 0.5, f"n{i % 7}")
    summary = reader.get_summary()
    assert summary is not None
    assert {s.name for s in summary.schemas.values()} == {"snorkel.bench.Sample"}
    assert all(s.encoding == "protobuf" for s in summary.schemas.values())
    assert {m.name: m.metadata for m in reader.iter_metadata()} == {
        "run": {"seed": "42", "git": "abc123"},
        "truth_profile": {"name": "heavy"},
    }
    (att,) = list(reader.iter_attachments())
    assert (att.name, att.media_type, att.data) == ("configs/vehicle.toml", "application/toml", b"mass_kg = 11.5\n")


def test_file_round_trip_info_and_iter_messages(tmp_path) -> None:
    path = tmp_path / "run.mcap"
    cfg = tmp_path / "tether.toml"
    cfg.write_text("latency_ms = 20\n")
    with Recorder(path, {"versions": {"snorkel-hil": "0.1.0"}}) as rec:
        rec.attach_file(cfg, name="configs/tether.toml")
        for i in range(300):
            rec.write("a", _sample(i), T0 + i * 10_000_000)
        for i in range(100):
            rec.write("b", _sample(i), T0 + i * 30_000_000)
    inf = logread.info(path)
    assert inf.complete and inf.message_count == 400
    assert {c.topic: c.message_count for c in inf.channels} == {"a": 300, "b": 100}
    assert inf.start_ns == T0 and inf.end_ns == T0 + 299 * 10_000_000
    assert inf.metadata == {"versions": {"snorkel-hil": "0.1.0"}}
    assert inf.attachments == [{"name": "configs/tether.toml", "media_type": "application/toml", "size_bytes": 16}]
    msgs = list(logread.iter_messages(path, topics=["b"]))
    assert [m.message.seq for m in msgs] == list(range(100))
    times = [m.log_time_ns for m in logread.iter_messages(path)]
    assert times == sorted(times) and len(times) == 400


def test_topic_type_is_fixed() -> None:
    from google.protobuf.timestamp_pb2 import Timestamp

    rec = Recorder(io.BytesIO())
    rec.write("a", _sample(1), T0)
    with pytest.raises(TypeError, match="snorkel.bench.Sample"):
        rec.write("a", Timestamp(seconds=1), T0)
    rec.write("ts", Timestamp(seconds=1), T0)  # another type on another topic: its own schema
    rec.close()


def test_chunks_are_closed_by_time(tmp_path) -> None:
    """A slow stream still reaches the disk within chunk_duration_s (what a kill -9 would find)."""
    path = tmp_path / "slow.mcap"
    rec = Recorder(path, chunk_duration_s=0.2)
    for i in range(30):
        rec.write("a", _sample(i), T0 + i)
        time.sleep(0.02)
    time.sleep(0.25)
    rec.tick()
    rep = logread.check(path)  # file still open, no footer
    assert not rep.complete
    assert rep.message_count == 30  # tick() closed the last (old) chunk
    assert rep.chunks_read >= 2
    rec.close()


def test_missing_or_bad_folder_raises_log_error(tmp_path) -> None:
    with pytest.raises(LogError, match="no-such-folder.*folder does not exist"):
        Recorder(tmp_path / "no-such-folder" / "x.mcap")
    (tmp_path / "plainfile").write_text("")
    with pytest.raises(LogError, match="plainfile"):
        Recorder(tmp_path / "plainfile" / "x.mcap")


def _open_as_nobody(path: str) -> str:
    """Open a Recorder at `path` in a forked child that dropped root for `nobody`; its error text."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: only the open, then _exit (no pytest teardown in the child)
        try:
            os.close(r)
            os.setgroups([])
            os.setgid(65534)
            os.setuid(65534)
            try:
                Recorder(path)
                msg = "opened"
            except LogError as e:
                msg = str(e)
            os.write(w, msg.encode())
        finally:
            os._exit(0)
    os.close(w)
    with os.fdopen(r, "rb") as f:
        out = f.read().decode()
    os.waitpid(pid, 0)
    return out


def test_unwritable_folder_raises_log_error(tmp_path) -> None:
    """A folder the recorder may not write names the cause. Root ignores mode bits, so as root
    (CI here) the open runs in a forked child that became `nobody`, in a folder it may enter."""
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        try:
            with pytest.raises(LogError, match="permission denied"):
                Recorder(ro / "x.mcap")
        finally:
            ro.chmod(0o700)
        return
    import tempfile

    with tempfile.TemporaryDirectory() as top:  # under /tmp, not the root-only pytest basetemp
        os.chmod(top, 0o755)
        ro = os.path.join(top, "ro")
        os.mkdir(ro)
        os.chmod(ro, 0o555)
        out = _open_as_nobody(os.path.join(ro, "x.mcap"))
    assert "permission denied" in out and "x.mcap" in out, out


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_full_disk_at_open_raises_log_error() -> None:
    with pytest.raises(LogError, match="disk full"):
        Recorder("/dev/full")


class _FillingStream(io.BytesIO):
    """A file that fills up after `limit` bytes (ENOSPC), like a full disk mid-run."""

    def __init__(self, limit: int) -> None:
        super().__init__()
        self.limit = limit

    def write(self, b) -> int:  # type: ignore[override]
        if self.tell() + len(b) > self.limit:
            raise OSError(errno.ENOSPC, "No space left on device")
        return super().write(b)


def test_disk_full_mid_run_fails_once_and_caller_continues() -> None:
    errors: list[LogError] = []
    rec = Recorder(_FillingStream(20_000), chunk_duration_s=0.01, compression="none", on_error=errors.append)
    written = 0
    for i in range(5000):
        written += rec.write("a", _sample(i), T0 + i)
        if i % 100 == 0:
            time.sleep(0.011)
    rec.add_metadata("late", {"k": "v"})  # ignored, no raise
    rec.close()  # no raise
    assert rec.state is RecorderState.FAILED
    assert len(errors) == 1 and errors[0] is rec.error
    assert "disk full" in str(rec.error)
    assert 0 < written < 5000 and rec.dropped == 5000 - written


def test_queue_multi_producer_counts(tmp_path) -> None:
    path = tmp_path / "q.mcap"
    q = RecorderQueue(Recorder(path))

    def produce(k: int) -> None:
        for i in range(2000):
            assert q.put(f"t{k}", _sample(i), T0 + i * 1000 + k)

    threads = [threading.Thread(target=produce, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    q.add_metadata("run", {"scenario": "yaw-step"})
    for t in threads:
        t.join()
    q.close()
    assert q.error is None and q.dropped == 0
    inf = logread.info(path)
    assert {c.topic: c.message_count for c in inf.channels} == {f"t{k}": 2000 for k in range(4)}
    assert inf.metadata == {"run": {"scenario": "yaw-step"}}
    for k in range(4):
        assert [m.message.seq for m in logread.iter_messages(path, [f"t{k}"])] == list(range(2000))


def test_queue_drops_when_full_and_never_blocks() -> None:
    gate = threading.Event()

    class Slow(io.BytesIO):
        def write(self, b) -> int:  # type: ignore[override]
            gate.wait(5)
            return super().write(b)

    rec = Recorder(io.BytesIO())
    rec._stream = Slow()  # noqa: SLF001 - make the disk hang after open
    rec._writer._Writer__stream = rec._stream  # noqa: SLF001
    q = RecorderQueue(rec, maxsize=100)
    rec._chunk_duration_ns = 0  # flush on every message, so the thread blocks on the "disk"
    t = time.perf_counter()
    results = [q.put("a", _sample(i), T0 + i) for i in range(1000)]
    elapsed = time.perf_counter() - t
    gate.set()
    q.close()
    assert elapsed < 4.0  # a put that waited for the disk would have waited 5 s (the gate)
    assert results.count(False) == q.dropped_queue_full > 0
    assert rec.message_count == results.count(True)


def test_bench_recorder_reports_its_rates_and_message_size() -> None:
    # the rates are benchmark figures (`perf --suite log`), judged there, not here
    r = bench_recorder(20_000, 0.5)
    assert set(r) >= {"recorder_msgs_per_s", "mcap_raw_msgs_per_s"}
    assert 60 <= r["message_bytes"] <= 140
    assert r["recorder_msgs_per_s"] > 0 and r["mcap_raw_msgs_per_s"] > 0, r


def test_queue_reports_a_rejected_item_once_and_keeps_recording(tmp_path) -> None:
    from google.protobuf.timestamp_pb2 import Timestamp

    errors: list[LogError] = []
    path = tmp_path / "r.mcap"
    q = RecorderQueue(Recorder(path, on_error=errors.append))
    q.put("a", _sample(0), T0)
    q.put("a", Timestamp(seconds=1), T0 + 1)
    q.put("a", Timestamp(seconds=2), T0 + 2)
    q.put("a", _sample(1), T0 + 3)
    q.close()
    assert len(errors) == 1 and "rejected" in str(errors[0]) and q.rejected == 2
    assert [m.message.seq for m in logread.iter_messages(path)] == [0, 1]
