"""Why a stream stopped: the :class:`StopReason` kinds and the exceptions that carry one.

The summary's ``stop_reason`` is text for people (its wording is the JSON contract,
docs/hil.md); what code decides on (the stop path, the CLI's exit code) is the kind beside
it.  This module is the master's lowest: the cycle, the stop path and the bridge all
import it, it imports none of them (nor canopen).  The signals that ask for a stop (SIGINT, SIGTERM,
SIGHUP) only set an :class:`Interrupt` (:func:`stop_signals`): the master stops at a clean
point.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from enum import Enum

__all__ = ["STOP_SIGNALS", "Interrupt", "Refused", "StopReason", "StreamStopped",
           "describe_signal", "signal_exit_code", "stop_signals"]

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class StopReason(Enum):
    """What ended a stream early (the summary's ``stop_kind``; None: it ran to the end)."""

    INTERRUPTED = "interrupted"
    """A stop signal (SIGINT, SIGTERM, SIGHUP) or Ctrl-C: ``interrupted (<signal>)``."""
    LEFT_ENABLED = "left_enabled"
    """The drive left operation enabled (a fault, its own quick stop): it stops itself."""
    LEFT_OPERATIONAL = "left_operational"
    """The drive left NMT operational (no PDOs: its rest is confirmed by SDO)."""
    TIMEOUT = "timeout"
    """The drive did not answer (feedback, SYNC), or reach what was asked (a state,
    following its target), within its timeout."""
    LOG_FAILED = "log_failed"
    """The frame log failed: stopped so that no frame goes unlogged."""
    REFUSED = "refused"
    """The drive was refused before anything moved (its state, position, configuration)."""
    LINK = "link"
    """The drive's set-up (boot, identity, PDOs, its stop limits) failed."""
    SDO = "sdo"
    """An SDO transfer failed."""
    BUS = "bus"
    """The bus failed (python-can, the OS)."""
    STOPPED = "stopped"
    """Any other stop the master decided (a planner, a move that did not settle)."""
    ERROR = "error"
    """An unexpected exception (re-raised after the stop)."""


class StreamStopped(Exception):
    """The stream ended early; ``reason`` says why, ``kind`` what (:class:`StopReason`)."""

    def __init__(self, reason: str, kind: StopReason = StopReason.STOPPED) -> None:
        super().__init__(reason)
        self.reason = reason
        self.kind = kind


class Refused(StreamStopped):
    """The stream was refused before anything moved; ``parameter`` and ``value`` name what
    the CLI's ``error: <parameter>=<value>: <reason>`` line shows."""

    def __init__(self, reason: str, parameter: str = "node", value: object = None) -> None:
        super().__init__(reason, StopReason.REFUSED)
        self.parameter, self.value = parameter, value


class Interrupt(threading.Event):
    """A stop asked from outside the bridge: set by a signal, which it remembers."""

    def __init__(self) -> None:
        super().__init__()
        self.signum: int | None = None

    def request(self, signum: int) -> None:
        """Ask for the stop (a signal handler's whole work)."""
        self.signum = signum
        self.set()

    @property
    def label(self) -> str:
        """How the stop reason names it: ``Ctrl-C`` for SIGINT, else the signal's name."""
        return describe_signal(self.signum)


def describe_signal(signum: int | None) -> str:
    """How a stop by ``signum`` is named in the summary.

    Parameters
    ----------
    signum : int or None
        The signal's number, or None when none is known.

    Returns
    -------
    str
        ``Ctrl-C`` for SIGINT (or none known), else the signal's name (``SIGTERM``).
    """
    if signum is None or signum == signal.SIGINT:
        return "Ctrl-C"
    return signal.Signals(signum).name


def signal_exit_code(signum: int | None) -> int:
    """The shell's exit code for a run ended by a signal.

    Parameters
    ----------
    signum : int or None
        The signal's number (None: SIGINT).

    Returns
    -------
    int
        128 + its number (SIGINT: 130).
    """
    return 128 + int(signum or signal.SIGINT)


@contextmanager
def stop_signals(interrupt: Interrupt) -> Iterator[Interrupt]:
    """While the block runs, SIGINT, SIGTERM and SIGHUP only set ``interrupt``.

    The previous handlers come back after it.  Outside the main thread (where Python
    cannot install handlers) nothing is changed.

    Parameters
    ----------
    interrupt : Interrupt
        Set, with the signal's number, by any of :data:`STOP_SIGNALS`.

    Yields
    ------
    Interrupt
        ``interrupt``.
    """
    if threading.current_thread() is not threading.main_thread():
        yield interrupt
        return
    previous = {s: signal.signal(s, lambda signum, _frame: interrupt.request(signum))
                for s in STOP_SIGNALS}
    try:
        yield interrupt
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
