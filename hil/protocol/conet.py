"""canopen's ``Network`` on a python-can bus the caller reads: no notifier thread.

The drive loop and the bridge read the bus themselves (timing, virtual time) and
hand every frame to :meth:`Network.notify`, so canopen's SDO, NMT, EMCY and
heartbeat services run in the reading thread.  Sends retry briefly when the
interface's transmit queue is full (SocketCAN's ENOBUFS) and can be observed
(the bridge's log and counters).  canopen itself is imported on the first use of
:class:`BusNetwork` (a command's ``--help`` imports this module for :func:`library_log`).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import cache
from typing import TYPE_CHECKING

import can

if TYPE_CHECKING:
    import canopen

__all__ = ["LIBRARY_LOGGERS", "BusNetwork", "library_log", "send_retrying"]

LIBRARY_LOGGERS = ("canopen", "can")
"""The libraries whose log records a CLI routes (:func:`library_log`)."""

BusNetwork: type[canopen.Network]
"""A canopen network whose frames the owner reads (``feed(msg)``) and whose sends it may
watch (``BusNetwork(bus, on_send=None)``): built, and canopen imported, on first access
(the module's ``__getattr__``)."""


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


@cache
def _bus_network() -> type[canopen.Network]:
    """:class:`BusNetwork`, defined on first use: its base imports canopen."""
    import canopen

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

    BusNetwork.__qualname__ = "BusNetwork"
    return BusNetwork


def __getattr__(name: str) -> type[canopen.Network]:
    """:data:`BusNetwork`, built on first access."""
    if name == "BusNetwork":
        return _bus_network()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _Collect(logging.Handler):
    def __init__(self, into: list[str]) -> None:
        super().__init__(logging.WARNING)
        self.into = into

    def emit(self, record: logging.LogRecord) -> None:
        try:
            line = f"{record.name.split('.')[0]}: {record.getMessage()}"
        except (TypeError, ValueError):            # a malformed record: keep its template
            line = f"{record.name.split('.')[0]}: {record.msg}"
        if line not in self.into:
            self.into.append(line)


@contextmanager
def library_log() -> Iterator[list[str]]:
    """While the block runs, the CAN libraries' warnings and errors are collected, never
    printed: with no logging configured Python prints them to stderr as they come (canopen's
    "Transfer aborted by client ..." before the CLI's own error line).

    Yields
    ------
    list of str
        "<library>: <message>", each once, in order: for the summary's warnings.
    """
    lines: list[str] = []
    handler = _Collect(lines)
    saved = []
    for name in LIBRARY_LOGGERS:
        log = logging.getLogger(name)
        saved.append((log, log.propagate))
        log.addHandler(handler)
        log.propagate = False
    try:
        yield lines
    finally:
        for log, propagate in saved:
            log.removeHandler(handler)
            log.propagate = propagate
