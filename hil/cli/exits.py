"""The exit codes of ``msic-hil stream`` and ``msic-hil calibrate`` and their last lines.

One place for both commands: 0 a run to the end; 1 stopped (the drive brought to rest), a
bus that failed, or (calibrate) not verified; 2 refused before anything moved (a usage
error, a drive that refused: an ``error:`` line, with ``--json`` also a JSON object); 3 a
stop the drive did not finish in the time its own limits give; a stop signal 128 + its
number (SIGINT 130, SIGTERM 143, SIGHUP 129), after the same stop sequence.  Every
``error:`` line goes to stderr (``--json`` output on stdout stays one object).
"""

from __future__ import annotations

import json
import math
import sys
from typing import Any, NoReturn

import click

from msic.errors import MsicError
from msic_hil.master.stream.stops import StopReason, describe_signal, signal_exit_code
from msic_hil.master.summary.report import Summary

__all__ = ["EXIT_INTERRUPTED", "EXIT_OK", "EXIT_STOPPED", "EXIT_STOP_FAILED", "EXIT_USAGE",
           "bus_failed", "error_fields", "exit_code", "fail", "interrupted_before_motion",
           "refuse", "stop_failed_line"]

EXIT_OK = 0
EXIT_STOPPED = 1
EXIT_USAGE = 2
EXIT_STOP_FAILED = 3
"""The drive was not at rest within the time its own limits give (named in the summary)."""
EXIT_INTERRUPTED = 130
"""SIGINT; SIGTERM 143, SIGHUP 129 (128 + the signal), after the same stop sequence."""


def fail(message: str, code: int, obj: dict[str, Any] | None = None) -> NoReturn:
    """``error: <message>`` on stderr (and ``obj`` as JSON on stdout), then exit ``code``.

    Parameters
    ----------
    message : str
        The line after ``error:``.
    code : int
        The exit code.
    obj : dict, optional
        Printed as one JSON object after the line (``--json``).

    Returns
    -------
    NoReturn
        Never: it raises SystemExit with the exit code.
    """
    click.echo(f"error: {message}", err=True)
    if obj is not None:
        click.echo(json.dumps(obj))
    sys.exit(code)


def error_fields(exc: MsicError) -> dict[str, Any]:
    """A refusal's JSON fields: ``parameter``, ``value`` (JSON-safe), ``allowed``.

    Parameters
    ----------
    exc : MsicError
        The refusal.

    Returns
    -------
    dict
        The three fields.
    """
    value = exc.value if isinstance(exc.value, (int, float, str, bool, type(None))) \
        else str(exc.value)
    if isinstance(value, float) and not math.isfinite(value):
        value = str(value)
    return {"parameter": exc.parameter, "value": value, "allowed": exc.allowed}


def refuse(exc: MsicError, as_json: bool, **extra: Any) -> NoReturn:
    """The one-line refusal (with ``as_json`` also its object), exit 2.

    Parameters
    ----------
    exc : MsicError
        What was refused.
    as_json : bool
        Also print ``{"error", "parameter", "value", "allowed", **extra}``.
    **extra
        More keys of the JSON object.

    Returns
    -------
    NoReturn
        Never: it raises SystemExit with the exit code.
    """
    fail(str(exc), EXIT_USAGE,
         {"error": str(exc), **error_fields(exc), **extra} if as_json else None)


def bus_failed(description: str, exc: BaseException) -> NoReturn:
    """``error: bus <description>: <exc>``, exit 1 (the bus failed under the run).

    Parameters
    ----------
    description : str
        The bus, as the run's first line named it.
    exc : BaseException
        What failed.

    Returns
    -------
    NoReturn
        Never: it raises SystemExit with the exit code.
    """
    fail(f"bus {description}: {exc}", EXIT_STOPPED)


def interrupted_before_motion(signum: int | None, as_json: bool) -> NoReturn:
    """``stopped: interrupted (<signal>) before anything moved``, exit 128 + the signal.

    Parameters
    ----------
    signum : int or None
        The signal (None: SIGINT).
    as_json : bool
        Also print ``{"error": null, "signal", "stream": null}``.

    Returns
    -------
    NoReturn
        Never: it raises SystemExit with the exit code.
    """
    what = describe_signal(signum)
    click.echo(f"stopped: interrupted ({what}) before anything moved", err=True)
    if as_json:
        click.echo(json.dumps({"error": None, "signal": what, "stream": None}))
    sys.exit(signal_exit_code(signum))


def stop_failed_line(node: int, s: Summary, see_summary: bool = False) -> str:
    """The last line of a run whose stop did not finish (after ``error: ``).

    Parameters
    ----------
    node : int
        The drive's node ID.
    s : Summary
        The run's summary (``stop_failed`` set).
    see_summary : bool
        End with "(see the summary's stop_reason)" (the stream's line).

    Returns
    -------
    str
        ``drive=<node>: its stop did not finish within ...``.
    """
    v = s.drive_velocity_counts_per_s
    return (f"drive={node}: its stop did not finish within the {s.stop_budget_s:.3g} s its "
            f"limits give; it is {s.drive_state} at "
            f"{'an unknown velocity' if v is None else f'{v:.0f} counts/s'}"
            + (" (see the summary's stop_reason)" if see_summary else ""))


def exit_code(s: Summary, signum: int | None, signalled: bool | None = None) -> int:
    """The exit code of a run that reached the drive.

    Parameters
    ----------
    s : Summary
        The run's summary.
    signum : int or None
        The stop signal received, if any.
    signalled : bool, optional
        The run counts as ended by a signal [its stop was an interrupt and a signal is
        known]; 128 + ``signum`` (None: 130) then.

    Returns
    -------
    int
        3 a stop that did not finish; 0 a run to the end; 128 + the signal an interrupted
        run; 1 another stop.
    """
    if s.stop_failed:
        return EXIT_STOP_FAILED
    if s.stop_reason is None:
        return EXIT_OK
    if signalled is None:
        signalled = s.stop_kind is StopReason.INTERRUPTED and signum is not None
    return signal_exit_code(signum) if signalled else EXIT_STOPPED
