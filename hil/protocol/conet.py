"""canopen's ``Network`` on a python-can bus the caller reads: no notifier thread.

The drive loop and the bridge read the bus themselves (timing, virtual time) and
hand every frame to :meth:`Network.notify`, so canopen's SDO, NMT, EMCY and
heartbeat services run in the reading thread.  Sends retry briefly when the
interface's transmit queue is full (SocketCAN's ENOBUFS) and can be observed
(the bridge's log and counters).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import can
import canopen

__all__ = ["BusNetwork", "send_retrying"]


def send_retrying(bus: can.BusABC, msg: can.Message, attempts: int = 50) -> None:
    """Send, retrying briefly when the interface's transmit queue is full (ENOBUFS).

    Parameters
    ----------
    bus : can.BusABC
        The bus.
    msg : can.Message
        The frame.
    attempts : int
        Sends tried, 0.5 ms apart.

    Raises
    ------
    can.CanOperationError
        Still full after the last attempt.
    """
    for i in range(attempts):
        try:
            bus.send(msg)
            return
        except can.CanOperationError:
            if i == attempts - 1:
                raise
            time.sleep(0.0005)


class BusNetwork(canopen.Network):
    """A canopen network whose frames the owner reads and whose sends it may watch."""

    def __init__(self, bus: can.BusABC,
                 on_send: Callable[[can.Message], None] | None = None) -> None:
        super().__init__(bus)
        self.on_send = on_send

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        msg = can.Message(is_extended_id=can_id > 0x7FF, arbitration_id=can_id,
                          data=bytes(data), is_remote_frame=remote)
        with self.send_lock:
            msg.timestamp = time.time()
            send_retrying(self.bus, msg)
            if self.on_send is not None:
                self.on_send(msg)

    def feed(self, msg: can.Message) -> None:
        """One received frame to canopen's subscribers (what its notifier would do)."""
        if not (msg.is_error_frame or msg.is_remote_frame):
            self.notify(msg.arbitration_id, msg.data, msg.timestamp)
