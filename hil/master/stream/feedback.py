"""What the bridge knows of the drive, from its TPDOs, EMCYs and heartbeats.

The drive sends its TPDOs after each SYNC (transmission type 1): TPDO1
(statusword, position actual, and on drives that have it the SYNC cycle
counter 0x2002), then the sensor TPDOs (swing angle 0x2000, wall elevation
0x2001, REAL64).  Master cycle n is the n-th SYNC after NMT start (0-based),
the drive's counter n + 1; a sensor TPDO belongs to the cycle of the TPDO1
before it.  Without a counter the k-th TPDO1 is cycle k.
"""

from __future__ import annotations

import struct
from collections.abc import Callable

import can

from msic_hil.master.commission.link import Cobs
from msic_hil.protocol import cia402
from msic_hil.protocol.cia402 import State
from msic_hil.protocol.reasons import Reason

__all__ = ["NMT_NAMES", "Feedback"]

NMT_NAMES = {0: "boot-up", 4: "stopped", 5: "operational", 127: "pre-operational"}
_STATUS = struct.Struct("<Hi")
_STATUS_COUNTER = struct.Struct("<HiH")
_REAL64 = struct.Struct("<d")
_EMCY = struct.Struct("<HBBI")
_REASONS = frozenset(r.value for r in Reason)


def _real64(data: bytes) -> float:
    return float(_REAL64.unpack(data)[0])


class Feedback:
    """The drive as its frames tell it: state, position, sensors by cycle, EMCYs, NMT."""

    def __init__(self, cobs: Cobs, counter: bool,
                 decoders: dict[int, tuple[int, Callable[[bytes], float]]] | None = None,
                 ours: bool = True) -> None:
        self.cobs = cobs
        self.ours = ours
        """The msic drive: an EMCY's byte 3 is its fault reason, bytes 4-7 its SYNC count;
        any other drive's bytes 3-7 are its manufacturer's, kept raw (:attr:`emcy_bytes`)."""
        self.decoders = decoders or {}
        """Sensor TPDO COB-ID: (length, decode); default REAL64 (the crane's objects)."""
        self._status = _STATUS_COUNTER if counter else _STATUS
        self.counter = counter
        self.statusword: int | None = None
        self.position: int | None = None
        self.last_cycle = -1
        self._cur: int | None = None
        self.swing: dict[int, float] = {}
        self.slosh: dict[int, float] = {}
        self.positions: dict[int, int] = {}
        """Position actual (0x6064, counts) by cycle: the axis' motion as the drive made it."""
        self.fault_reason = Reason.NONE
        self.fault_cycle: int | None = None
        self.emcy: list[tuple[int, int, int]] = []
        """(code, reason, master cycle) of every EMCY received (another drive's: reason 0,
        the last cycle answered when it came)."""
        self.emcy_bytes: list[bytes] = []
        """Bytes 3-7 of every EMCY, as sent (the manufacturer-specific field)."""
        self.fault_code: int | None = None
        """The standard error code of the last EMCY that reported an error."""
        self.nmt_state: int | None = None
        self.operational = False
        """Seen operational since NMT start (a TPDO or a heartbeat saying so): a heartbeat
        sent before the drive took the start command is not a change."""
        self.rejected = 0
        self.lost = 0
        self.rejected_by: dict[str, int] = {}
        self.sdo_velocity: float | None = None
        """Counts/s the stop path measured by SDO once the drive left NMT operational."""

    @property
    def state(self) -> State | None:
        return None if self.statusword is None else cia402.state_of(self.statusword)

    @property
    def fault_label(self) -> str:
        """The fault as the drive told it: our reason, else the last EMCY's code with its
        manufacturer bytes raw, else "none"."""
        if self.fault_reason:
            return self.fault_reason.name.lower()
        if self.fault_code is not None and not self.ours:
            return f"EMCY 0x{self.fault_code:04X} [{self.emcy_bytes[-1].hex(' ')}]"
        return "none"

    @property
    def nmt_name(self) -> str | None:
        return None if self.nmt_state is None else NMT_NAMES.get(self.nmt_state,
                                                                 str(self.nmt_state))

    def _reject(self, what: str) -> None:
        self.rejected += 1
        self.rejected_by[what] = self.rejected_by.get(what, 0) + 1

    def take(self, msg: can.Message, ahead: int) -> None:
        """One frame; ``ahead``: a cycle number no earlier than the frame's."""
        cid, data, c = msg.arbitration_id, bytes(msg.data), self.cobs
        if cid == c.tpdo_status:
            if len(data) != self._status.size:
                self._reject("tpdo1:length")
                return
            if self.counter:
                sw, pos, ctr = self._status.unpack(data)
                cycle = ahead - ((ahead + 1 - ctr) & 0xFFFF)
            else:
                sw, pos = self._status.unpack(data)
                cycle = self.last_cycle + 1
            if cycle > self.last_cycle + 1 and self.last_cycle >= 0:
                self.lost += cycle - self.last_cycle - 1
            self.statusword, self.position = sw, pos
            self.positions[cycle] = pos
            self.operational, self.nmt_state = True, 5   # TPDOs only come in operational
            self.last_cycle = max(self.last_cycle, cycle)
            self._cur = cycle
        elif cid in (c.tpdo_swing, c.tpdo_slosh):
            size, decode = self.decoders.get(cid, (8, _real64))
            if len(data) != size:
                self._reject(f"tpdo{2 if cid == c.tpdo_swing else 3}:length")
                return
            into = self.swing if cid == c.tpdo_swing else self.slosh
            if self._cur is not None and self._cur not in into:
                into[self._cur] = decode(data)
            else:
                self.lost += 1          # its TPDO1 was lost: the cycle is unknown
        elif cid == c.emcy and len(data) == 8:
            code, _, reason, cyc = _EMCY.unpack(data)
            self.emcy_bytes.append(data[3:])
            if not self.ours:              # a manufacturer's bytes: never our reasons
                reason, cyc = 0, self.last_cycle + 1
            self.emcy.append((code, reason, cyc - 1))
            if code:
                self.fault_code = code
            if code and (reason or not self.ours):
                self.fault_cycle = cyc - 1
                if reason:
                    self.fault_reason = Reason(reason) if reason in _REASONS else Reason.NONE
        elif cid == c.heartbeat and len(data) >= 1:
            self.nmt_state = data[0] & 0x7F
            self.operational |= self.nmt_state == 5

    def velocity(self, rate: float) -> float | None:
        """The axis' velocity, counts/s: position actual over the last two cycles answered
        (by SDO once the drive has left NMT operational); None where unknown.

        Parameters
        ----------
        rate : float
            Drive cycles per second.
        """
        if self.sdo_velocity is not None and self.left_operational:
            return self.sdo_velocity
        a, b = self.positions.get(self.last_cycle), self.positions.get(self.last_cycle - 1)
        return None if a is None or b is None else float(a - b) * rate

    @property
    def left_operational(self) -> bool:
        return self.operational and self.nmt_state not in (None, 5)
