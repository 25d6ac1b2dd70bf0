"""CAN fault confinement of one emulated node (the HCS12 MSCAN's, as every CAN controller's).

ISO 11898-1 (CAN 2.0B spec, section 7 "Fault confinement"), the rules used here:

- a transmitter that detects an error adds 8 to its transmit error counter (TEC); each frame it
  transmits successfully subtracts 1 (not below 0);
- a receiver that detects an error adds 1 to its receive error counter (REC); each frame it
  receives successfully subtracts 1, and a REC above 127 is set back to 119..127 (here 119);
- **error-active** while TEC <= 127 and REC <= 127; **error-passive** when either exceeds 127;
  **bus-off** when TEC exceeds 255.  A bus-off node sends nothing;
- bus-off recovery: after 128 occurrences of 11 consecutive recessive bits the node is
  error-active again with TEC = REC = 0: 1408 bit times, 2.816 ms at the DBC's 500 kbit/s
  (``recovery_s``);
- the controller retransmits a frame that failed at once, until it succeeds or the node goes
  bus-off (automatic retransmission, as the MSCAN does).

vcan and udp carry no error frames, so the errors come from the faults injected into the node
(docs/can.md "CAN error states"): the ``corrupt`` fault makes a fraction ``value`` (0 < value <= 1)
of the node's transmission attempts fail, spread evenly (attempt n fails when
floor((n + 1) * value) > floor(n * value)), so the timing is deterministic.  Each failed attempt
occupies the frame's bits plus an error frame (error flag 6 + delimiter 8 + intermission 3 bits)
on the node's bus time line; frames asked for while bus-off are discarded (the board's firmware
drops its queue on bus-off, as CANopen slaves do).

The node reports its state the CANopen way, with an EMCY frame (its DBC ``EMCY_<NODE>``) sent
first when it can next transmit: 0x8120 on entering error-passive, 0x8140 after recovering from
bus-off, 0x0000 (error reset) when back to error-active from error-passive.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

#: Counter steps and limits (ISO 11898-1, 7.x).
TX_ERROR_STEP = 8
RX_ERROR_STEP = 1
PASSIVE_ABOVE = 127
BUS_OFF_ABOVE = 255
REC_AFTER_PASSIVE_SUCCESS = 119
#: Bus-off recovery: 128 occurrences of 11 consecutive recessive bits.
RECOVERY_OCCURRENCES = 128
RECOVERY_RECESSIVE_BITS = 11
#: Error frame after a failed attempt: error flag 6 + error delimiter 8 + intermission 3 bits.
ERROR_FRAME_BITS = 6 + 8 + 3

ERROR_ACTIVE, ERROR_PASSIVE, BUS_OFF = "error_active", "error_passive", "bus_off"
STATES = (ERROR_ACTIVE, ERROR_PASSIVE, BUS_OFF)

#: CANopen EMCY error codes (CiA 301, table "Emergency error codes").
EMCY_ERROR_RESET = 0x0000
EMCY_ERROR_PASSIVE = 0x8120
EMCY_BUS_OFF_RECOVERED = 0x8140
#: CANopen error register (object 0x1001): bit 0 generic error, bit 4 communication error.
ERROR_REGISTER_COMMUNICATION = 0x11

Frame = tuple[str, dict[str, float]]


@dataclass(frozen=True)
class ErrorCounters:
    """TEC and REC of one node; every method returns the new counters."""

    tec: int = 0
    rec: int = 0

    @property
    def state(self) -> str:
        if self.tec > BUS_OFF_ABOVE:
            return BUS_OFF
        if self.tec > PASSIVE_ABOVE or self.rec > PASSIVE_ABOVE:
            return ERROR_PASSIVE
        return ERROR_ACTIVE

    def tx_error(self) -> ErrorCounters:
        return replace(self, tec=self.tec + TX_ERROR_STEP)

    def tx_success(self) -> ErrorCounters:
        return replace(self, tec=max(0, self.tec - 1))

    def rx_error(self) -> ErrorCounters:
        return replace(self, rec=self.rec + RX_ERROR_STEP)

    def rx_success(self) -> ErrorCounters:
        if self.rec > PASSIVE_ABOVE:
            return replace(self, rec=REC_AFTER_PASSIVE_SUCCESS)
        return replace(self, rec=max(0, self.rec - 1))


def recovery_s(bitrate_bit_s: float) -> float:
    """Bus-off recovery time (s): 128 x 11 recessive bits."""
    return RECOVERY_OCCURRENCES * RECOVERY_RECESSIVE_BITS / bitrate_bit_s


@dataclass(frozen=True)
class Transition:
    """One change of state, at bus time ``t_s`` (for logs and tests)."""

    t_s: float
    state: str
    tec: int
    rec: int


@dataclass
class CanController:
    """The fault-confinement stage a node's frames go through before they reach the bus.

    ``frame_bits(message)``: bits on the wire of that message (the DBC's DLC, worst-case stuffing);
    ``emcy_message``: the node's EMCY frame name in the DBC.
    """

    node: str
    bitrate_bit_s: float
    frame_bits: Callable[[str], int]
    emcy_message: str
    counters: ErrorCounters = ErrorCounters()
    bus_t_s: float = -math.inf  # the node's position on its bus time line
    recover_at_s: float = math.inf  # bus-off: when the recovery sequence completes
    attempts: int = 0  # transmission attempts since the corrupt fault began
    received: int = 0  # frames received since the corrupt_rx fault began
    bus_offs: int = 0
    transitions: list[Transition] = field(default_factory=list)
    _emcy: list[int] = field(default_factory=list)  # codes waiting to be sent

    @property
    def state(self) -> str:
        return self.counters.state

    def _set(self, counters: ErrorCounters, t_s: float) -> None:
        before = self.counters.state
        self.counters = counters
        after = counters.state
        if after == before:
            return
        self.transitions.append(Transition(t_s, after, counters.tec, counters.rec))
        if after == ERROR_PASSIVE and before == ERROR_ACTIVE:
            self._emcy.append(EMCY_ERROR_PASSIVE)
        elif after == ERROR_ACTIVE and before == ERROR_PASSIVE:
            self._emcy.append(EMCY_ERROR_RESET)
        elif after == BUS_OFF:
            self.bus_offs += 1
            self._emcy.clear()  # nothing queued survives bus-off
            self.recover_at_s = t_s + recovery_s(self.bitrate_bit_s)

    def _recover_if_due(self) -> None:
        if self.counters.state == BUS_OFF and self.bus_t_s + 1e-12 >= self.recover_at_s:
            t = self.recover_at_s
            self.recover_at_s = math.inf
            self._set(ErrorCounters(), t)
            self._emcy.append(EMCY_BUS_OFF_RECOVERED)

    def _corrupted(self, fraction: float) -> bool:
        n = self.attempts
        self.attempts += 1
        return math.floor((n + 1) * fraction + 1e-12) > math.floor(n * fraction + 1e-12)

    def _send_one(self, frame: Frame, fraction: float) -> bool:
        """Attempt ``frame`` until it succeeds (True) or the node goes bus-off (False)."""
        bits = self.frame_bits(frame[0])
        while True:
            if self.counters.state == BUS_OFF:
                return False
            if fraction > 0.0 and self._corrupted(fraction):
                self.bus_t_s += (bits + ERROR_FRAME_BITS) / self.bitrate_bit_s
                self._set(self.counters.tx_error(), self.bus_t_s)
                continue
            self.bus_t_s += bits / self.bitrate_bit_s
            self._set(self.counters.tx_success(), self.bus_t_s)
            return True

    def passes_unchanged(self, corrupt: float = 0.0) -> bool:
        """True when :meth:`transmit` would give its frames back unchanged: a healthy node (no
        ``corrupt`` fault, counters 0, nothing to report); checked before building its arguments."""
        if corrupt <= 0.0:
            self.attempts = 0
            c = self.counters
            return not self._emcy and not c.tec and not c.rec and self.recover_at_s == math.inf
        return False

    def transmit(
        self, t_s: float, frames: list[Frame], corrupt: float = 0.0, step: int = 0, fault_bits: int = 0
    ) -> list[Frame]:
        """The frames of ``frames`` that reach the bus at instant ``t_s`` (EMCY frames first).

        ``corrupt``: the fraction of attempts that fail (the node's ``corrupt`` fault; 0: none).
        A healthy node (no fault, counters 0, nothing to report) gets ``frames`` back unchanged.
        """
        if self.passes_unchanged(corrupt):
            return frames
        self.bus_t_s = max(self.bus_t_s, t_s)
        self._recover_if_due()
        out: list[Frame] = []
        while self._emcy and self.counters.state != BUS_OFF:
            code = self._emcy[0]
            emcy = (
                self.emcy_message,
                {
                    "error_code": float(code),
                    "error_register": float(ERROR_REGISTER_COMMUNICATION if code else 0),
                    "fault_bits": float(fault_bits),
                    "step": float(step & 0xFFFF),
                },
            )
            if not self._send_one(emcy, corrupt):
                break
            self._emcy.pop(0)
            out.append(emcy)
        for fr in frames:
            if self._send_one(fr, corrupt):
                out.append(fr)
        return out

    def receive(self, t_s: float, n: int, fraction: float) -> list[bool]:
        """``n`` frames the node receives at instant ``t_s``, a fraction ``fraction`` of them failing its
        receive checks (the node's ``corrupt_rx`` fault), spread as the transmit errors are: frame m
        fails when floor((m+1)p) > floor(mp).  REC + 1 per error, - 1 per good frame (REC > 127 back to
        119); error-passive above 127 (EMCY 0x8120 at the node's next transmission), never bus-off.
        Returns, per frame, whether the node took it (a frame with a receive error is discarded here)."""
        out = []
        for _ in range(n):
            m = self.received
            self.received += 1
            bad = math.floor((m + 1) * fraction + 1e-12) > math.floor(m * fraction + 1e-12)
            self._set(self.counters.rx_error() if bad else self.counters.rx_success(), t_s)
            out.append(not bad)
        return out


def controller_for(node: str, codec) -> CanController:  # noqa: ANN001 - a drivers.can_codec.CanCodec
    """The controller of ``node`` with the DBC's bitrate, frame lengths and EMCY message."""
    from drivers.can_codec import frame_bits

    return CanController(node, float(codec.bitrate), lambda m: frame_bits(codec.length(m)), f"EMCY_{node.upper()}")
