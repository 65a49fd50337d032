"""The drive's fault reporting: EMCY producer, error code, error register, error history.

CiA 301 / 402 names: EMCY (emergency object, COB-ID 0x1014), error register
(0x1001), pre-defined error field (0x1003, the last 8 codes, newest first),
error code (0x603F, the code of the fault the axis is in).  Each EMCY carries
the fault's :class:`~msic_hil.drive.axis.Reason` and the SYNC cycle in its
manufacturer-specific bytes, so a master can say at which tick the drive stopped.

A service of the drive (:mod:`msic_hil.drive.node` composes it): it is given what it
needs, canopen's EMCY producer and NMT slave of the drive's ``LocalNode``, the axis, the
SYNC count, the list the sent EMCYs are recorded in, and never the drive itself.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import TYPE_CHECKING

from canopen.emcy import EmcyProducer
from canopen.nmt import NmtBase

from msic_hil.protocol.cia402 import State
from msic_hil.protocol.reasons import Reason

if TYPE_CHECKING:
    from msic_hil.drive.axis import Axis
    from msic_hil.protocol.conet import BusNetwork

__all__ = ["EMCY_CODES", "EMCY_PDO_TOO_LONG", "EMCY_SYNC_LENGTH", "ERROR_REGISTER_BITS",
           "EmcyReporter"]

EMCY_CODES = {Reason.PDO_LENGTH: 0x8210, Reason.WATCHDOG: 0x8250, Reason.BUS_SILENT: 0x8100,
              Reason.HEARTBEAT: 0x8130, Reason.NMT_STOPPED: 0x8100,
              Reason.FOLLOWING_ERROR: 0x8611, Reason.V_MAX: 0xFF05, Reason.A_MAX: 0xFF06,
              Reason.MODE: 0xFF09}
"""EMCY error code of each fault (CiA 301 / 402; 0xFFxx: device specific)."""
EMCY_PDO_TOO_LONG = 0x8220
EMCY_SYNC_LENGTH = 0x8240
ERROR_REGISTER_BITS = {0x81: 0x11, 0x82: 0x11, 0x86: 0x21, 0xFF: 0x81}
"""Error register (0x1001) by the code's high byte: generic + communication / profile /
manufacturer."""
HISTORY = 8
"""Codes kept in the pre-defined error field (0x1003)."""
_PAYLOAD = struct.Struct("<BI")


class EmcyReporter:
    """EMCYs of one drive and the objects that report its errors.

    ``pdo_length_code`` is the code of the last wrong RPDO length (0x8210 short, 0x8220
    long), which the fault reaction it starts reports.  Nothing is sent before
    :meth:`attach`.

    Parameters
    ----------
    producer : canopen.emcy.EmcyProducer
        The drive's ``LocalNode.emcy`` (its COB-ID follows 0x1014).
    nmt : canopen.nmt.NmtBase
        The drive's ``LocalNode.nmt``: EMCY only in pre-operational and operational.
    axis : Axis
        Whether a fault is present (the error code 0x603F).
    cycle : callable
        The drive's SYNC count now, sent in the manufacturer-specific bytes.
    sent : list
        Where each EMCY sent is recorded as (code, reason, cycle) (``DriveStats.emcy``).
    """

    def __init__(self, producer: EmcyProducer, nmt: NmtBase, axis: Axis,
                 cycle: Callable[[], int], sent: list[tuple[int, int, int]]) -> None:
        self.producer = producer
        self.nmt = nmt
        self.axis = axis
        self.cycle = cycle
        self.sent = sent
        self.network: BusNetwork | None = None
        self.history: list[int] = []
        self.error_code = 0
        self.pdo_length_code = EMCY_CODES[Reason.PDO_LENGTH]

    def attach(self, network: BusNetwork) -> None:
        """The drive is on ``network``: EMCYs go out from now on (NMT allowing).

        Parameters
        ----------
        network : BusNetwork
            The network the drive's node is on.
        """
        self.network = network

    def error_register(self) -> int:
        """0x1001 now.

        Returns
        -------
        int
            0 without a present error, else the register bits of the error code's class.
        """
        return ERROR_REGISTER_BITS.get(self.error_code >> 8, 0x01) if self.error_code else 0

    def error_field(self, sub: int) -> int:
        """0x1003 sub ``sub``: the number of codes (sub 0), else the sub-th newest (0 if none).

        Parameters
        ----------
        sub : int
            Sub-index read.

        Returns
        -------
        int
            The count or the code.
        """
        if sub == 0:
            return len(self.history)
        return self.history[sub - 1] if sub <= len(self.history) else 0

    def on_fault(self, reason: Reason) -> None:
        """The axis started a fault reaction (or a quick stop for a fault): its EMCY."""
        code = EMCY_CODES.get(reason, 0x1000)
        if reason is Reason.PDO_LENGTH:
            code = self.pdo_length_code
        self.send(code, reason)

    def reset(self) -> None:
        """The fault was reset: no present error, and the error-reset EMCY (code 0)."""
        self.error_code = 0
        self.send(0, Reason.NONE)

    def send(self, code: int, reason: Reason) -> None:
        """Record ``code`` and send its EMCY where NMT allows (pre-operational, operational).

        Parameters
        ----------
        code : int
            EMCY error code; 0 is the error reset.
        reason : Reason
            Why, sent with the SYNC cycle in the manufacturer-specific bytes.
        """
        cycle = self.cycle()
        if code:
            if self.axis.state in (State.FAULT_REACTION_ACTIVE, State.FAULT):
                self.error_code = code
            self.history.insert(0, code)
            del self.history[HISTORY:]
        if self.nmt.state in ("PRE-OPERATIONAL", "OPERATIONAL") and self.network is not None:
            reg = ERROR_REGISTER_BITS.get(code >> 8, 0x01) if code else 0
            self.producer.send(code, reg, _PAYLOAD.pack(int(reason), cycle))
            self.sent.append((code, int(reason), cycle))
