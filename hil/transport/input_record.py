"""The vehicle loop's own inputs, recorded at the I/O edge (issue 12; docs/replay.md).

In real time wall-clock values enter the vehicle software: the clock at each ingest (a node's
age), the health clock of each step (stale/lost, so the safe action), the steps its timer
triggers, the frames a stall drops, and what the link thread changed between two steps.  The loop
(hil.transport.vehicle_loop.run_vehicle) hands each of them to an :class:`InputRecorder`, which
writes one ``snorkel.VehicleInput`` per decision (drivers/proto/vehicle_input.proto) through
``put``; the vehicle's CAN tap (hil.run_log.CanTap.input_recorder) numbers them in the sequence
of its CAN frames, so a record's place in that sequence says which frames came before it.
VehicleSoftware stays pure: nothing here touches it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from drivers.proto import AppliedInput, VehicleInput

K = VehicleInput.Kind


class InputRecorder:
    """One ``VehicleInput`` per loop decision; ``clocks`` collects the ingest clocks meanwhile
    (the loop appends to it, one float per frame ingested: the whole per-frame cost)."""

    def __init__(self, put: Callable[[VehicleInput], None]) -> None:
        self._put = put
        self.clocks: list[float] = []  # clk() of each frame ingested since the last record, s
        self.records = 0

    def _emit(self, msg: VehicleInput) -> None:
        if self.clocks:
            msg.ingest_clock_s.extend(self.clocks)
            self.clocks = []
        self.records += 1
        self._put(msg)

    def step(self, k: int, timer: bool, health_now_s: float, applied: Iterable[AppliedInput] = ()) -> None:
        """Control step ``k`` ran (on a complete SYNC, or on the timer) with node ages judged at
        ``health_now_s`` after ``applied`` (commands, mode changes) took effect."""
        msg = VehicleInput(kind=K.STEP_TIMER if timer else K.STEP_SYNC, step=k, health_now_s=health_now_s)
        if applied:
            msg.applied.extend(applied)
        self._emit(msg)

    def late_sync(self, k: int) -> None:
        """A SYNC for a step already run on the timer: its frames are taken, no step runs."""
        self._emit(VehicleInput(kind=K.LATE_SYNC, step=k))

    def resync(self, k: int, to_step: int) -> None:
        """Steps k .. to_step - 1 got no control (the world was ahead)."""
        self._emit(VehicleInput(kind=K.RESYNC, step=k, to_step=to_step))

    def stall(self, k: int) -> None:
        """The loop did not run: the frame just received (if it was to be ingested) and the rx
        frames up to the next DRAIN_END are dropped."""
        self._emit(VehicleInput(kind=K.STALL, step=k))

    def drain_end(self, k: int, dropped: int) -> None:
        self._emit(VehicleInput(kind=K.DRAIN_END, step=k, dropped=dropped))
