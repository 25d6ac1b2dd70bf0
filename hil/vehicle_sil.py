"""Software in the loop: the world in the vehicle's process, no CAN bus, the real link.

The same objects as `snorkel-hil vehicle --station` (one vehicle, fed three ways: HIL over the
bus, SIL here, replay from a log): ``Bench.make_vehicle`` (VehicleSoftware), ``hil.vehicle_link.VehicleLink`` (its Zenoh
session, telemetry, commands, presence, failsafe, late-joiner snapshot), and the world's
operator-fault queryable (``drivers.link.fault_relay.FaultRelayServer`` applying through
``hil.faults.apply_fault_command``), declared on the vehicle's own session instead of a
world process's.  Frames go through the DBC codec as in ``hil.runner.run_inproc``; only the
bus is missing.  What differs from HIL is the clock: node ages are judged on simulated time.

Two ways to drive it:
- ``step(n)``: the caller steps (deterministic: snapshot tests, with ``link.wall_ns`` fixed);
- ``start(rate=1.0)``: a thread steps at ``rate`` x real time until ``stop()`` (Pilot tests,
  the station's perf suite when no private network namespace can be had).
"""

from __future__ import annotations

import threading
import time
from typing import Any

from drivers.can_codec import CanCodec
from drivers.link.fault_relay import FaultRelayServer
from hil.faults import apply_fault_command
from hil.runner import SETPOINT_MESSAGES, Bench
from hil.vehicle_inputs import VehicleInputs
from hil.vehicle_link import VehicleLink, bench_config


class SilVehicle:
    """See the module docstring.  ``listen``: the link's Zenoh endpoint(s), comma-separated."""

    def __init__(
        self,
        vehicle_id: str,
        listen: str,
        *,
        scenario: str = "sine-yaw-demo",
        controllers: str | None = None,
        seed: int | None = None,
        station_mode: bool = True,
        control_period_s: float | None = None,
        telemetry_hz: float | None = None,
        failsafe_s: float = 1.0,
        lease_ms: int = 500,
        security: Any = None,
        fault_wait_s: float = 0.5,
    ) -> None:
        self.bench = bench = Bench.load(scenario, controllers, None, seed)
        if control_period_s is not None:  # as `snorkel-hil vehicle --control-period` (validated the same way)
            bench.ctrl = type(bench.ctrl).model_validate(
                {**bench.ctrl.model_dump(by_alias=True), "control_period_s": control_period_s}
            )
        self.period_s = period = bench.ctrl.control_period_s
        self.codec = codec = CanCodec()
        self.world = bench.make_world(codec)
        self.inputs = VehicleInputs()
        self.link = VehicleLink(
            vehicle_id,
            listen,
            station_mode,
            telemetry_hz or 1.0 / period,
            period,
            failsafe_s=failsafe_s,
            security=security,
            scenario=bench.scenario.name,
            config=bench_config(bench),
            lease_ms=lease_ms,
        )
        self._fid = {m: codec.frame_id(m) for m in codec.message_names()}
        self._deliver(self.world.start(), 0.0)
        self.vehicle = bench.make_vehicle(self.inputs, codec)
        self.link.attach(self.vehicle)
        world = self.world
        self.faults = FaultRelayServer(
            self.link.session, vehicle_id, lambda m: apply_fault_command(world, m, wait_s=fault_wait_s)
        )
        self.k = 0
        self.out: Any = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.failure: BaseException | None = None

    # ---- stepping --------------------------------------------------------------------------

    def _deliver(self, frames: list, t_s: float) -> None:
        enc, dec, fid = self.codec.encode, self.codec.decode, self._fid
        for name, sig in frames:
            n, s = dec(fid[name], enc(name, sig))
            self.inputs.ingest(n, s, t_s)

    def step(self, n: int = 1) -> Any:
        """``n`` control steps: vehicle, link (telemetry, failsafe), setpoints through the DBC, world."""
        codec, period = self.codec, self.period_s
        for _ in range(n):
            k, t = self.k, self.k * period
            with self.link.lock:
                out = self.vehicle.step(t, health_now_s=t)
            self.link.on_step(k, out, self.bench.n_steps, t)
            applied = {}
            for i, msg in enumerate(SETPOINT_MESSAGES):
                data = codec.encode(msg, {"thrust_setpoint_N": out.setpoints_N[i], "step": k & 0xFFFF})
                applied[i] = codec.decode(self._fid[msg], data)[1]["thrust_setpoint_N"]
            self.world.apply_setpoints(applied, t)
            self._deliver(self.world.advance(), t + period)
            self.k, self.out = k + 1, out
        return self.out

    def start(self, rate: float = 1.0) -> SilVehicle:
        """Step in a thread at ``rate`` x real time (a failure is kept in ``failure``; ``check()``)."""

        def run() -> None:
            t0 = time.monotonic()
            try:
                while not self._stop.is_set():
                    self.step()
                    delay = t0 + self.k * self.period_s / rate - time.monotonic()
                    if delay > 0:
                        self._stop.wait(delay)
            except BaseException as err:  # noqa: BLE001 - surfaced by check()
                self.failure = err

        self._thread = threading.Thread(target=run, name="sil-vehicle", daemon=True)
        self._thread.start()
        return self

    def check(self) -> None:
        self.link.server.check()
        if self.failure is not None:
            raise RuntimeError(f"SIL vehicle failed: {self.failure}") from self.failure

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
        try:
            self.faults.close()
        except Exception:  # noqa: BLE001 - the session may be closing
            pass
        self.link.close()

    def __enter__(self) -> SilVehicle:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.stop()
