"""The drive's NMT slave reactions and its heartbeat consumer (CiA 301).

canopen's ``LocalNode`` switches the NMT state and produces the heartbeat
(0x1017); what a drive does on each change is added here: reset node (0x81)
and reset communication (0x82) restore the EDS values (application objects
too for reset node) and boot again; entering operational restarts the SYNC
count and the PDOs; leaving operational while enabled is reacted to as 0x6007
(abort connection option code) says, 1: fault, 3: quick stop.  The consumer
heartbeat (0x1016) watches the master: a heartbeat missing for its consumer
time is EMCY 0x8130 and, while enabled, the same reaction.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from msic_hil.protocol import od as O
from msic_hil.protocol.cia402 import State
from msic_hil.protocol.reasons import Reason

if TYPE_CHECKING:
    from msic_hil.drive.node import CanopenDrive

__all__ = ["EMCY_HEARTBEAT", "NmtSlave"]

EMCY_HEARTBEAT = 0x8130


class NmtSlave:
    """NMT state changes and the master's heartbeat, for one drive."""

    def __init__(self, drive: CanopenDrive) -> None:
        self.drive = drive
        self.previous = "INITIALISING"
        self.consumer: tuple[int, float] | None = None
        """(master node, consumer time in s) from 0x1016 sub 1; None: not monitored."""
        self.seen: float | None = None
        self.lost = False

    def reset_consumer(self) -> None:
        """No heartbeat monitored (power-on, reset communication)."""
        self.consumer, self.seen, self.lost = None, None, False

    def set_consumer(self, entry: int) -> None:
        """0x1016 sub 1 written: master node (bits 16-22) and consumer time in ms (0-15).

        Parameters
        ----------
        entry : int
            The object's value; node 0 or time 0 stops monitoring.
        """
        node, ms = (entry >> 16) & 0x7F, entry & 0xFFFF
        self.consumer = (node, ms / 1000.0) if node and ms else None
        self.seen, self.lost = None, False
        net = self.drive.network
        if net is not None and node:
            net.subscribe(0x700 + node, self.on_heartbeat)

    def boot(self) -> None:
        """Boot-up message, then pre-operational with the heartbeat producer (0x1017)."""
        nmt = self.drive.local.nmt
        nmt.send_command(0x81)        # INITIALISING: sends the boot-up frame
        nmt.state = "PRE-OPERATIONAL"
        self.previous = "PRE-OPERATIONAL"

    def on_nmt(self, can_id: int, data: bytearray, ts: float) -> None:
        """After LocalNode's own NMT handler: react to the state it switched to."""
        d = self.drive
        if len(data) != 2:
            d.stats.reject("nmt:length")
            return
        state, prev = d.nmt_state, self.previous
        self.previous = state
        if state == "INITIALISING":              # reset node (0x81) / communication (0x82)
            self.abort_connection()
            d.power_on(application=data[0] == 0x81)
            self.boot()
        elif state == "OPERATIONAL" and prev != state:
            d.sync_count = 0
            d.pdos.restart()
        elif prev == "OPERATIONAL" and state != prev:
            self.abort_connection()

    def abort_connection(self) -> None:
        """Communication lost while enabled: 0x6007 (1 fault, 3 quick stop)."""
        axis = self.drive.axis
        if axis.state is State.OPERATION_ENABLED or axis.state is State.SWITCHED_ON:
            axis.fault(Reason.NMT_STOPPED, quick_stop=self._quick())

    def on_heartbeat(self, can_id: int, data: bytearray, ts: float) -> None:
        if self.consumer is not None and can_id == 0x700 + self.consumer[0]:
            self.seen = self.drive.clock()
            self.lost = False

    def poll(self, now: float) -> None:
        """The consumer time checked at ``now`` (the drive's clock), between frames.

        Parameters
        ----------
        now : float
            The drive's clock, s.
        """
        hb = self.consumer
        if hb is None or self.seen is None or self.lost:
            return
        if now - self.seen > hb[1]:
            self.lost = True
            d = self.drive
            with d.lock:
                if d.axis.state is State.OPERATION_ENABLED:
                    d.axis.fault(Reason.HEARTBEAT, quick_stop=self._quick())
                else:
                    d.emcy.send(EMCY_HEARTBEAT, Reason.HEARTBEAT)

    def _quick(self) -> bool:
        return self.drive.value(O.ABORT_CONNECTION) == 3
