"""The drive's NMT slave reactions and its heartbeat consumer (CiA 301).

canopen's ``LocalNode`` switches the NMT state and produces the heartbeat
(0x1017); what a drive does on each change is added here: reset node (0x81)
and reset communication (0x82) restore the EDS values (application objects
too for reset node) and boot again; entering operational restarts the SYNC
count and the PDOs; leaving operational while enabled is reacted to as 0x6007
(abort connection option code) says, 1: fault, 3: quick stop.  The consumer
heartbeat (0x1016) watches the master: a heartbeat missing for its consumer
time is EMCY 0x8130 and, while enabled, the same reaction.

A service of the drive (:mod:`msic_hil.drive.node` composes it): it is given canopen's NMT
slave of the drive's ``LocalNode``, the axis, the clock and the lock, its EMCY reporter,
and what the drive does on a reset and on entering operational as callables; never the
drive itself.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from canopen.nmt import NmtBase

from msic_hil.protocol import od as O
from msic_hil.protocol.cia402 import State
from msic_hil.protocol.reasons import Reason

if TYPE_CHECKING:
    from msic_hil.drive.axis import Axis
    from msic_hil.drive.emcy import EmcyReporter
    from msic_hil.protocol.conet import BusNetwork

__all__ = ["EMCY_HEARTBEAT", "NmtSlave"]

EMCY_HEARTBEAT = 0x8130


class NmtSlave:
    """NMT state changes and the master's heartbeat, for one drive.

    Parameters
    ----------
    nmt : canopen.nmt.NmtBase
        The drive's ``LocalNode.nmt`` (its state, the boot-up message).
    axis : Axis
        Reacted on when communication is lost.
    emcy : EmcyReporter
        EMCY 0x8130 when the master's heartbeat is lost while not enabled.
    value : callable
        ``value(index, sub)``: an object's present value (0x6007).
    clock : callable
        The drive's supervision clock, monotonic s.
    lock : threading.RLock
        The drive's lock (one frame at a time), taken for the heartbeat's reaction.
    reject : callable
        ``reject(key)``: count a rejected frame.
    on_reset : callable
        ``on_reset(application)``: the dictionary restored (reset node: True, reset
        communication: False), before the boot-up message.
    on_operational : callable
        Entering operational: the SYNC count and the PDOs start afresh.
    """

    def __init__(self, nmt: NmtBase, axis: Axis, emcy: EmcyReporter,
                 value: Callable[[int, int], Any], clock: Callable[[], float],
                 lock: threading.RLock, reject: Callable[[str], None],
                 on_reset: Callable[[bool], None], on_operational: Callable[[], None]) -> None:
        self.nmt = nmt
        self.axis = axis
        self.emcy = emcy
        self.value = value
        self.clock = clock
        self.lock = lock
        self.reject = reject
        self.on_reset = on_reset
        self.on_operational = on_operational
        self.network: BusNetwork | None = None
        self.previous = "INITIALISING"
        self.consumer: tuple[int, float] | None = None
        """(master node, consumer time in s) from 0x1016 sub 1; None: not monitored."""
        self.seen: float | None = None
        self.lost = False

    def attach(self, network: BusNetwork) -> None:
        """The drive is on ``network``: NMT commands reacted to (after ``LocalNode``'s own
        handler, subscribed before), the master's heartbeat subscribed when 0x1016 is set.

        Parameters
        ----------
        network : BusNetwork
            The network the drive's node is on.
        """
        self.network = network
        network.subscribe(0, self.on_nmt)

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
        net = self.network
        if net is not None and node:
            net.subscribe(0x700 + node, self.on_heartbeat)

    def boot(self) -> None:
        """Boot-up message, then pre-operational with the heartbeat producer (0x1017)."""
        nmt = self.nmt
        nmt.send_command(0x81)        # INITIALISING: sends the boot-up frame
        nmt.state = "PRE-OPERATIONAL"
        self.previous = "PRE-OPERATIONAL"

    def on_nmt(self, can_id: int, data: bytearray, ts: float) -> None:
        """After LocalNode's own NMT handler: react to the state it switched to."""
        if len(data) != 2:
            self.reject("nmt:length")
            return
        state, prev = self.nmt.state, self.previous
        self.previous = state
        if state == "INITIALISING":              # reset node (0x81) / communication (0x82)
            self.abort_connection()
            self.on_reset(data[0] == 0x81)
            self.boot()
        elif state == "OPERATIONAL" and prev != state:
            self.on_operational()
        elif prev == "OPERATIONAL" and state != prev:
            self.abort_connection()

    def abort_connection(self) -> None:
        """Communication lost while enabled: 0x6007 (1 fault, 3 quick stop)."""
        axis = self.axis
        if axis.state is State.OPERATION_ENABLED or axis.state is State.SWITCHED_ON:
            axis.fault(Reason.NMT_STOPPED, quick_stop=self._quick())

    def on_heartbeat(self, can_id: int, data: bytearray, ts: float) -> None:
        if self.consumer is not None and can_id == 0x700 + self.consumer[0]:
            self.seen = self.clock()
            self.lost = False

    def refresh(self) -> None:
        """The drive was busy (building a table), not the master silent: its heartbeat is
        timed from now, if one was seen."""
        if self.seen is not None:
            self.seen = self.clock()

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
            with self.lock:
                if self.axis.state is State.OPERATION_ENABLED:
                    self.axis.fault(Reason.HEARTBEAT, quick_stop=self._quick())
                else:
                    self.emcy.send(EMCY_HEARTBEAT, Reason.HEARTBEAT)

    def _quick(self) -> bool:
        return self.value(O.ABORT_CONNECTION, 0) == 3
