"""Benchmark of the MCAP recorder (`snorkel-hil perf --suite log`): messages per second of
drivers.recorder.Recorder against mcap's raw Writer on the same messages, measured in the same run;
and what recording costs the vehicle's control loop per step: bare, with its CAN tap, and with the
tap and its input record (issue 12, :func:`bench_vehicle_recording`).

Also the message class the benchmark (and the log tests) write: a ~100-byte protobuf built from a
descriptor, so it does not depend on drivers/proto.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any

from mcap.writer import Writer as McapWriter
from mcap_protobuf.schema import build_file_descriptor_set

from drivers.recorder import Recorder, RecorderQueue

_BENCH_CLASS: type | None = None


def bench_message_class() -> type:
    """A ~100-byte protobuf message (``snorkel.bench.Sample``) for benchmarks and tests.

    Built from a descriptor so the benchmark does not depend on drivers/proto.
    Fields: stamp_ns (int64), seq (uint64), name (string), x, y, z, roll, pitch,
    yaw, u, v, w (double).
    """
    global _BENCH_CLASS
    if _BENCH_CLASS is None:
        from google.protobuf import descriptor_pb2, descriptor_pool
        from google.protobuf.message_factory import GetMessageClass

        fdp = descriptor_pb2.FileDescriptorProto(
            name="snorkel_bench_sample.proto", package="snorkel.bench", syntax="proto3"
        )
        msg = fdp.message_type.add(name="Sample")
        F = descriptor_pb2.FieldDescriptorProto
        fields = [("stamp_ns", F.TYPE_INT64), ("seq", F.TYPE_UINT64), ("name", F.TYPE_STRING)]
        fields += [(n, F.TYPE_DOUBLE) for n in ("x", "y", "z", "roll", "pitch", "yaw", "u", "v", "w")]
        for i, (n, t) in enumerate(fields, start=1):
            msg.field.add(name=n, number=i, type=t, label=F.LABEL_OPTIONAL)
        pool = descriptor_pool.DescriptorPool()
        pool.Add(fdp)
        _BENCH_CLASS = GetMessageClass(pool.FindMessageTypeByName("snorkel.bench.Sample"))
    return _BENCH_CLASS


def _bench_messages(n: int) -> list[Any]:
    cls = bench_message_class()
    t0 = time.time_ns()
    return [
        cls(
            stamp_ns=t0 + i * 1_000_000,
            seq=i,
            name="snorkel-1/nav/pose/ekf",
            x=i * 0.1,
            y=1.5,
            z=-2.25,
            roll=0.01,
            pitch=-0.02,
            yaw=i * 1e-3,
            u=0.3,
            v=-0.1,
            w=0.05,
        )
        for i in range(n)
    ]


def bench_recorder(n: int = 50_000, seconds: float = 5.0, folder: str | None = None) -> dict[str, float]:
    """Messages per second of the Recorder vs mcap's raw Writer on the same messages.

    Both write ``n`` ~100-byte messages on 4 topics to a real file in
    ``folder`` (default: a temp folder), serializing each message (the raw
    writer is given ``SerializeToString()`` of the same objects, zstd, 1 MiB
    chunks: mcap's defaults).  The trials alternate until ``seconds`` is spent
    (at least one each); the best rate of each is reported.  Also reports the
    rate the control loop sees through :class:`RecorderQueue` (``put`` only)
    and end to end (until the file is closed).
    """
    msgs = _bench_messages(n)
    topics = [f"snorkel/bench/t{i}" for i in range(4)]
    stamps = [m.stamp_ns for m in msgs]
    best = {"recorder": 0.0, "raw": 0.0, "queue_put": 0.0, "queue_total": 0.0}
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        deadline = time.perf_counter() + seconds
        trial = 0
        while trial == 0 or time.perf_counter() < deadline:
            p = os.path.join(tmp, f"t{trial}")
            # -- raw mcap writer
            t = time.perf_counter()
            with open(p + "raw.mcap", "wb") as f:
                w = McapWriter(f)
                w.start()
                fds = build_file_descriptor_set(type(msgs[0])).SerializeToString()
                sid = w.register_schema(type(msgs[0]).DESCRIPTOR.full_name, "protobuf", fds)
                chans = [w.register_channel(tp, "protobuf", sid) for tp in topics]
                for i, m in enumerate(msgs):
                    w.add_message(chans[i & 3], stamps[i], m.SerializeToString(), stamps[i])
                w.finish()
            best["raw"] = max(best["raw"], n / (time.perf_counter() - t))
            # -- recorder
            t = time.perf_counter()
            rec = Recorder(p + "rec.mcap")
            for i, m in enumerate(msgs):
                rec.write(topics[i & 3], m, stamps[i])
            rec.close()
            best["recorder"] = max(best["recorder"], n / (time.perf_counter() - t))
            # -- through the queue
            t = time.perf_counter()
            q = RecorderQueue(Recorder(p + "q.mcap"), maxsize=n + 1)
            for i, m in enumerate(msgs):
                q.put(topics[i & 3], m, stamps[i])
            t_put = time.perf_counter()
            q.close()
            t_end = time.perf_counter()
            best["queue_put"] = max(best["queue_put"], n / (t_put - t))
            best["queue_total"] = max(best["queue_total"], n / (t_end - t))
            for suffix in ("raw.mcap", "rec.mcap", "q.mcap"):
                os.unlink(p + suffix)
            trial += 1
    return {
        "recorder_msgs_per_s": round(best["recorder"]),
        "mcap_raw_msgs_per_s": round(best["raw"]),
        "recorder_queue_put_msgs_per_s": round(best["queue_put"]),
        "recorder_queue_msgs_per_s": round(best["queue_total"]),
        "message_bytes": len(msgs[0].SerializeToString()),
        "messages": n,
        "trials": trial,
    }


def bench_vehicle_recording(repeats: int = 5, scenario: str = "sine-yaw-demo", controller: str = "pi") -> dict:
    """What recording costs the vehicle's control loop per step, on the frames of one recorded run.

    A lockstep log of ``scenario`` is recorded first (a subprocess).  Then, in this process:

    - the recording edge alone: the CAN tap's work for every frame of the run (hil.run_log.CanTap,
      a CanFrame with its DBC decoding into the MCAP queue; the baseline) and the input record's
      for every record of it (the ingest clocks appended, one VehicleInput per step into the same
      queue), per step;
    - the whole vehicle loop (hil.transport.vehicle_loop.run_vehicle on the run's received frames
      through the replay's bus handle, hil.replay.engine.LogBus: no bus wait): bare, with the CAN
      tap, and with the tap and the input record.

    Variants alternate ``repeats`` times, the best of each is reported (a shared machine: the loop
    figures carry the noise of the queue's writer thread, the edge figures less).  Also the
    serialized bytes per step of the input record and of the CAN record.
    """
    from drivers import logread
    from drivers.can_codec import CanCodec
    from hil.replay.engine import LogBus
    from hil.replay.perf import record_log
    from hil.replay.settings import settings_for
    from hil.replay.source import read_log
    from hil.run_log import CanTap
    from hil.transport.frames import FramePort
    from hil.transport.vehicle_loop import run_vehicle

    with tempfile.TemporaryDirectory(prefix="snorkel-perf-vrec-") as d:
        log = os.path.join(d, "lockstep.mcap")
        record_log(Path(log), scenario, controller)
        codec = CanCodec()
        recorded = read_log(log, codec.frame_ids_sent_by("vehicle"))
        settings = settings_for(recorded)
        n = settings.n_steps or len(recorded.inputs)
        sync_id, hb_id = codec.frame_id("SYNC"), codec.frame_id("HEARTBEAT_VEHICLE")
        frames = [(f.arbitration_id, f.data, f.stamp_ns, "tx" if f.tx else "rx") for f in recorded.frames]
        inputs = [x for _, x in recorded.inputs]
        best = dict.fromkeys(("edge_tap", "edge_input", "bare", "tap", "tap_input"), float("inf"))

        def edge(variant: str, path: str) -> float:
            tap = CanTap(LogBus([], sync_id, hb_id), codec, path, "perf", "replay")
            rec = tap.input_recorder()
            t = time.perf_counter()
            if variant == "edge_tap":
                for fid, data, ns, direction in frames:
                    tap._put(fid, data, ns, direction, False)
            else:
                clocks = rec.clocks
                for x in inputs:
                    for c in x.ingest_clock_s:
                        clocks.append(c)
                    rec.step(x.step, False, x.health_now_s)  # commands: a handful per run
                    clocks = rec.clocks
            dt = time.perf_counter() - t
            tap.close()
            return dt

        def loop(variant: str, path: str) -> float:
            bus = LogBus(recorded.frames, sync_id, hb_id)
            tap = None if variant == "bare" else CanTap(bus, codec, path, "perf", "replay")
            rec = tap.input_recorder() if tap is not None and variant == "tap_input" else None
            port = FramePort(bus, codec)
            t = time.perf_counter()
            _, stats = run_vehicle(settings.bench, port, "lockstep", n, stop=lambda: bus.exhausted, input_record=rec)
            dt = time.perf_counter() - t
            if tap is not None:
                tap.close()  # not timed: the queue's thread writes the file (in the vehicle process too)
            if stats["steps"] != n:
                raise RuntimeError(f"perf vehicle recording: {variant} ran {stats['steps']} of {n} steps")
            return dt

        for trial in range(repeats):
            for variant in best:
                path = os.path.join(d, f"{variant}{trial}.mcap")
                dt = edge(variant, path) if variant.startswith("edge") else loop(variant, path)
                best[variant] = min(best[variant], dt / n)
                if os.path.exists(path):
                    os.unlink(path)
        input_bytes = sum(len(x.SerializeToString()) for x in inputs)
        can_topic = next(c.topic for c in logread.info(log).channels if c.schema_name.endswith("CanFrame"))
        can_bytes = sum(len(m.message) for m in logread.iter_lean(log, [can_topic], decode=False))
    us = {k: v * 1e6 for k, v in best.items()}
    return {
        "can_tap_edge_us_per_step": round(us["edge_tap"], 1),
        "input_record_edge_us_per_step": round(us["edge_input"], 1),
        "input_record_percent_of_can_tap_edge": round(100.0 * us["edge_input"] / us["edge_tap"], 1),
        "vehicle_loop_bare_us_per_step": round(us["bare"], 1),
        "vehicle_loop_can_tap_us_per_step": round(us["tap"], 1),
        "vehicle_loop_can_tap_input_record_us_per_step": round(us["tap_input"], 1),
        "input_record_bytes_per_step": round(input_bytes / n, 1),
        "can_record_bytes_per_step": round(can_bytes / n, 1),
        "vehicle_recording_steps": n,
        "vehicle_recording_frames": len(frames),
    }
