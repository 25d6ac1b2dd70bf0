"""Build a run from a scenario (configs) and run it in-process: same world, same autopilot, same
DBC encode/decode and sample instants as over the bus, only without the bus (issue 3 parity)."""

from __future__ import annotations

import struct
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from drivers.can_codec import CanCodec
from hil import config as C
from hil.autopilot import Autopilot
from hil.record import RunRecord
from hil.thrusters import NAMES, Allocation
from hil.vehicle import VehicleSoftware
from hil.vehicle_inputs import VehicleInputs

if TYPE_CHECKING:
    from hil.world import World

SETPOINT_MESSAGES = tuple(f"THR_SETPOINT_{n.upper()}" for n in NAMES)


def parse_controllers(spec: str | None) -> dict[str, str]:
    """'afsm' sets all three DOFs; 'yaw=afsm,heave=pi' sets some (others PI)."""
    from hil.controllers import NAMES as CTRL

    out = {d: "pi" for d in C.DOFS}
    if not spec:
        return out
    if "=" not in spec:
        if spec not in CTRL:
            raise C.ConfigError(f"--controller: unknown controller '{spec}' (expected one of {', '.join(CTRL)})")
        return {d: spec for d in C.DOFS}
    for part in spec.split(","):
        dof, _, name = part.partition("=")
        dof, name = dof.strip(), name.strip()
        if dof not in C.DOFS:
            raise C.ConfigError(f"--controller: unknown DOF '{dof}' in '{part}' (expected {', '.join(C.DOFS)})")
        if name not in CTRL:
            raise C.ConfigError(
                f"--controller: unknown controller '{name}' in '{part}' (expected one of {', '.join(CTRL)})"
            )
        out[dof] = name
    return out


@dataclass
class Bench:
    """Everything a run is made of, loaded and validated once."""

    scenario: C.Scenario
    truth: C.TruthProfile
    vehicle: C.VehicleConfig
    thrusters: C.ThrustersConfig
    sensors: C.SensorsConfig
    ctrl: C.ControllersConfig
    controllers: dict[str, str]
    seed: int
    scenario_path: Path | None = None  # where the scenario came from (passed on to bus processes)
    plant_ref: str | None = None  # --plant as given (None: the scenario's own)

    @staticmethod
    def load(
        scenario: str | C.Scenario,
        controllers: str | dict[str, str] | None = None,
        plant: str | None = None,
        seed: int | None = None,
    ) -> Bench:
        sc = scenario if isinstance(scenario, C.Scenario) else C.load_scenario(scenario)
        ctl = controllers if isinstance(controllers, dict) else parse_controllers(controllers)
        path = None if isinstance(scenario, C.Scenario) else C.resolve("scenarios", scenario)
        return Bench(
            sc,
            C.load_plant(plant or sc.plant),
            C.load_vehicle(),
            C.load_thrusters(),
            C.load_sensors(),
            C.load_controllers(),
            ctl,
            sc.seed if seed is None else seed,
            path,
            plant,
        )

    def references(self) -> dict[str, C.ReferenceSpec]:
        return {d: self.scenario.reference_for(d) for d in C.DOFS}

    def make_world(self, codec: CanCodec) -> World:
        from hil.world import World  # here, not at import: the vehicle process never loads the plant

        return World(
            self.scenario,
            self.truth,
            self.vehicle,
            self.thrusters,
            self.sensors,
            codec,
            self.ctrl.control_period_s,
            self.seed,
        )

    def make_autopilot(self, inputs: VehicleInputs) -> Autopilot:
        return Autopilot(
            self.ctrl,
            self.vehicle.nominal,
            Allocation.from_config(self.thrusters),
            self.controllers,
            self.references(),
            inputs.sensors,
        )

    def make_vehicle(self, inputs: VehicleInputs, codec: CanCodec) -> VehicleSoftware:
        periods = {n: codec.heartbeat_period_s(n) for n in codec.node_names()}
        ids = {n: codec.node_id(n) for n in codec.node_names()}
        return VehicleSoftware(
            inputs, self.make_autopilot(inputs), periods, node_ids=ids, can_errors=C.load_can_errors()
        )

    def make_record(self) -> RunRecord:
        return RunRecord(self.scenario, self.thrusters.thrust_max_N, {d: r.kind for d, r in self.references().items()})

    @property
    def n_steps(self) -> int:
        return int(round(self.scenario.duration_s / self.ctrl.control_period_s))


def run_inproc(
    bench: Bench, codec: CanCodec | None = None, on_step=None, on_output=None, on_frame=None
) -> tuple[RunRecord, dict]:
    """Run the scenario with world and vehicle in this process, frames through the DBC codec.

    Recording hooks (hil.run_log.InprocLog): ``on_output(k, truth, vehicle, out)`` at every control
    instant (truth = the world's TruthSample at t_k, out = the VehicleOutput); ``on_frame(frame_id,
    data, t_s, direction)`` for every frame the vehicle receives ("rx") or sends ("tx").
    """
    t0 = time.perf_counter()
    codec = codec or CanCodec()
    world = bench.make_world(codec)
    inputs = VehicleInputs()
    # message name -> (frame id, encode, decode): the codec's generated functions, one lookup a frame
    fns = {m: codec.message_functions(m) for m in codec.message_names()}
    sp_fns = [fns[m] for m in SETPOINT_MESSAGES]
    transcode = {m: f.transcode for m, f in fns.items()}
    frames_n = 0

    ingest, ingest_all = inputs.ingest, inputs.ingest_all

    def deliver(frames, t_s):
        nonlocal frames_n
        try:
            if on_frame is None:  # no bytes wanted: the codec's decode(encode(sig)) in one call
                ingest_all([(name, transcode[name](sig)) for name, sig in frames], t_s)
            else:
                for name, sig in frames:
                    fid, enc, dec, _ = fns[name]
                    data = enc(sig)
                    on_frame(fid, data, t_s, "rx")
                    ingest(name, dec(data), t_s)
        except (KeyError, TypeError, OverflowError, struct.error):
            for name, sig in frames:  # encode is pure: the first frame it refuses gets its FrameError
                codec.encode(name, sig)
            raise
        frames_n += len(frames)

    deliver(world.start(), 0.0)
    vehicle = bench.make_vehicle(inputs, codec)
    record = bench.make_record()
    period = bench.ctrl.control_period_s
    for k in range(bench.n_steps):
        t = k * period
        out = vehicle.step(t)
        cs = out.step
        truth = world.truth()
        record.add(truth, cs)
        if on_output is not None:
            on_output(k, truth, vehicle, out)
        applied = {}
        for i, thrust in enumerate(cs.setpoints_N):
            fid, enc, dec, trans = sp_fns[i]
            sig = {"thrust_setpoint_N": thrust, "step": k & 0xFFFF}
            try:
                if on_frame is None:
                    applied[i] = trans(sig)["thrust_setpoint_N"]
                else:
                    data = enc(sig)
                    on_frame(fid, data, t, "tx")
                    applied[i] = dec(data)["thrust_setpoint_N"]
            except (KeyError, TypeError, OverflowError, struct.error):
                codec.encode(SETPOINT_MESSAGES[i], sig)
                raise
        frames_n += 4
        world.apply_setpoints(applied, t)
        if on_step is not None:
            on_step(k, world, cs)
        deliver(world.advance(), t + period)
    wall = time.perf_counter() - t0
    return record, {"transport": "inproc", "wall_s": wall, "bus_frames": frames_n}


def result_json(bench: Bench, record: RunRecord, info: dict, measured: bool = False) -> dict:
    ctl = bench.controllers
    name = ctl[bench.scenario.test_dof] if len(set(ctl.values())) > 1 else ctl["yaw"]
    out = {
        "scenario": bench.scenario.name,
        "controller": name,
        "controllers": dict(ctl),
        "transport": info["transport"],
        "seed": bench.seed,
        "plant": bench.truth.name,
        "sim_s": bench.n_steps * bench.ctrl.control_period_s,
        "wall_s": info["wall_s"],
        "dofs": record.metrics(measured=measured),
    }
    if not out["dofs"]:  # ended within the adaptation window: no norms, and why
        out["no_metrics"] = record.no_norms()
    if info["transport"] != "inproc":
        out["bus_frames"] = info["bus_frames"]
        if info.get("phases_s"):
            out["phases_s"] = info["phases_s"]  # start-up to the first SYNC, stepping, shutdown (wall s)
        if info.get("timing") and info["transport"].startswith("realtime"):
            out["timing"] = info["timing"]  # the vehicle's steps that real time made differ from lockstep
    return out


def run_scenario(
    scenario: str,
    controllers: str | dict | None = None,
    plant: str | None = None,
    seed: int | None = None,
    measured: bool = False,
) -> dict:
    bench = Bench.load(scenario, controllers, plant, seed)
    record, info = run_inproc(bench)
    return result_json(bench, record, info, measured)
