"""One session runner for ``msic-hil stream`` and ``msic-hil calibrate``.

What both commands do around their run: take the stop signals (SIGINT, SIGTERM, SIGHUP
only set an :class:`~msic_hil.master.stream.stops.Interrupt`, the master stops at a clean point)
and collect the CAN libraries' log lines (:func:`signals_and_library_log`); open the bus
the choice names, or the virtual drive in this process, and shut it down on every path
(:func:`on_bus`); keep a frame log, close it on every path and, when it failed, cut a text
log back to its last whole line (:class:`FrameLog`).  A bus that fails under the run is a
:class:`BusFailed`; a log python-can cannot open a :class:`LogNotOpened`: the CLIs turn
them into their ``error:`` lines (:mod:`msic_hil.cli.exits`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import can

from msic_hil.master.stream.stops import Interrupt, stop_signals
from msic_hil.protocol.library_log import library_log

__all__ = ["TEXT_LOGS", "BusFailed", "FrameLog", "LogNotOpened", "close_log", "on_bus",
           "salvage_log", "signals_and_library_log"]

TEXT_LOGS = (".asc", ".log", ".csv", ".trc")
"""python-can's text log formats: a failed one is cut back to its last whole line."""

T = TypeVar("T")


class BusFailed(Exception):
    """The bus failed under the run; ``description`` names it, ``cause`` is what failed."""

    def __init__(self, description: str, cause: BaseException) -> None:
        super().__init__(f"bus {description}: {cause}")
        self.description, self.cause = description, cause


class LogNotOpened(Exception):
    """python-can could not open the frame log ``path``; ``cause`` says why."""

    def __init__(self, path: str, cause: BaseException) -> None:
        super().__init__(f"log={path}: a file python-can can write ({cause})")
        self.path, self.cause = path, cause


@contextmanager
def signals_and_library_log(interrupt: Interrupt) -> Iterator[list[str]]:
    """While the block runs, a stop signal only sets ``interrupt`` and the CAN libraries'
    warnings are collected, not printed.

    Parameters
    ----------
    interrupt : Interrupt
        Set, with the signal's number, by SIGINT, SIGTERM or SIGHUP.

    Yields
    ------
    list of str
        The libraries' lines (for the summary's warnings).
    """
    with stop_signals(interrupt), library_log() as library:
        yield library


def on_bus(choice: Any, embedded: Callable[[], Any], run: Callable[[can.BusABC, Any], T]) -> T:
    """``run(bus, embedded_drive)`` on the bus ``choice`` names, shut down after it.

    Parameters
    ----------
    choice : BusChoice
        The bus, or (``choice.embedded``) the virtual drive in this process.
    embedded : callable
        Makes the :class:`~msic_hil.drive.embedded.EmbeddedDrive` (called only then).
    run : callable
        The run: the master's bus and the in-process drive (None on a real bus).

    Returns
    -------
    object
        What ``run`` returns.

    Raises
    ------
    BusFailed
        python-can or the OS failed (opening the bus or under the run).
    """
    try:
        if choice.embedded:
            emb = embedded()
            with emb as bus:
                return run(bus, emb)
        bus = choice.open()
        try:
            return run(bus, None)
        finally:
            bus.shutdown()
    except (can.CanError, OSError) as exc:
        raise BusFailed(choice.description, exc) from exc


def close_log(logger: can.Listener | None) -> str | None:
    """Flush and close a frame log; say why if that fails.

    Parameters
    ----------
    logger : can.Listener or None
        The log (None: there is none).

    Returns
    -------
    str or None
        ``<Error>: <message>`` when closing failed.
    """
    if logger is None:
        return None
    try:
        logger.stop()
        return None
    except (OSError, ValueError) as exc:
        return f"{type(exc).__name__}: {exc}"


def salvage_log(path: str) -> None:
    """A log that failed (a full disk) keeps what it wrote readable: a text log is cut back
    to its last whole line (a binary BLF keeps its whole containers).

    Parameters
    ----------
    path : str
        The log's file.
    """
    if Path(path).suffix.lower() not in TEXT_LOGS:
        return
    try:
        with open(path, "rb+") as f:
            data = f.read()
            f.truncate(data.rfind(b"\n") + 1)
    except OSError:
        pass


class FrameLog:
    """The run's frame log (python-can's writer by suffix), closed on every path.

    Parameters
    ----------
    path : str or None
        The file (None: no log).

    Raises
    ------
    LogNotOpened
        python-can cannot open it.
    """

    def __init__(self, path: str | None) -> None:
        self.path = path
        self.close_error: str | None = None
        """Why closing the log failed (None: it did not)."""
        try:
            self.logger: can.Listener | None = can.Logger(path) if path else None
        except (OSError, ValueError) as exc:
            raise LogNotOpened(str(path), exc) from exc

    def __enter__(self) -> FrameLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close_error = close_log(self.logger) if self.path else None

    def finish(self, log_error: str | None) -> str | None:
        """After the run: the log's error (the run's own first, else closing's); a failed
        text log cut back to its last whole line.

        Parameters
        ----------
        log_error : str or None
            The error the run saw while logging.

        Returns
        -------
        str or None
            The log's error, if any.
        """
        error = log_error or self.close_error
        if error and self.path:
            salvage_log(self.path)
        return error
