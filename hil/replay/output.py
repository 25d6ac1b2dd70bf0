"""`replay --out FILE.mcap`: the recorded run's telemetry beside the replayed software's.

Channels: the recorded log's own (every channel but ``can``, unchanged, so `review` draws the run
as it was) plus ``snorkel/<id>/replay_control`` and ``snorkel/<id>/replay_thrusters`` (snorkel.Control
and snorkel.Thrusters of the replayed vehicle, built by hil.telemetry.vehicle_messages as the logs
are).  `review` draws the replayed thrust setpoints on the recorded thrust plots
(``/thrust/<name>/setpoint_replayed``) and the replayed estimates beside the recorded ones
(``/afsm/<dof>/f_hat_replayed``...).  A CAN log has no telemetry: its recorded setpoints (decoded
from the vehicle's frames) go on ``snorkel/<id>/thrusters``.  Metadata ``replay`` says what was
replayed, with what software, and that a what-if run is open loop.
"""

from __future__ import annotations

import json
import os
from typing import Any

from drivers import logread
from drivers.link import keys
from drivers.proto import telemetry_pb2 as T
from drivers.recorder import Recorder
from hil.thrusters import NAMES


def write_replay_mcap(path: str | os.PathLike[str], log: Any, res: Any, settings: Any) -> None:
    vid = log.run.get("vehicle_id", "replay")
    period = settings.bench.ctrl.control_period_s
    meta = {k: v for k, v in log.metadata.items()}
    meta["replay"] = {
        "source": str(log.path),
        "steps": str(res.steps),
        "mismatches": str(res.mismatches),
        "open_loop": "true" if res.what_if else "false",
        "what_if": json.dumps(res.what_if),
        "controllers": json.dumps(settings.bench.controllers),
        "first_divergence": json.dumps(None if res.first_divergence is None else res.first_divergence.to_json()),
    }
    if "run" not in meta:
        meta["run"] = {
            "scenario": settings.bench.scenario.name,
            "control_period_s": repr(period),
            "thrust_max_N": repr(float(settings.bench.thrusters.thrust_max_N)),
            "vehicle_id": vid,
            "controllers": json.dumps(settings.bench.controllers),
            "transport": log.transport,
        }
    rec = Recorder(path, metadata=meta)  # LogError (unwritable path) names the file
    step_ns: list[int] = []
    try:
        if log.kind == "mcap":
            can_topics = {
                c.topic for c in logread.info(log.path).channels if c.schema_name.rsplit(".", 1)[-1] == "CanFrame"
            }
            for m in logread.iter_messages(log.path):
                if m.topic in can_topics:
                    continue
                rec.write(m.topic, m.message, m.log_time_ns, m.publish_time_ns, m.sequence)
                if m.topic.endswith("/control"):
                    step_ns.append(m.log_time_ns)
        else:
            for k, sp in enumerate(res.recorded_setpoints):
                ns = round(k * period * 1e9)
                msg = T.Thrusters(stamp_ns=ns, sim_time_s=k * period)
                for i, v in enumerate(sp):
                    msg.thrusters.add(name=NAMES[i], thrust_setpoint_N=v)
                rec.write(keys.key(vid, "thrusters"), msg, ns, ns)
        for k, msgs in enumerate(res.telemetry):
            ns = step_ns[k] if k < len(step_ns) else round(k * period * 1e9)
            for kind, msg in msgs.items():
                msg.stamp_ns = ns
                rec.write(f"{keys.root(vid)}/replay_{kind}", msg, ns, ns)
    finally:
        rec.close()
