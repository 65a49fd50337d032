"""The CAN libraries' log records, collected while a command runs, never printed.

With no logging configured Python prints canopen's and python-can's warnings to stderr
as they come (canopen's "Transfer aborted by client ..." before the CLI's own error
line); a command collects them for its summary instead.  A module of its own, free of
canopen: every command imports it at start-up.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["LIBRARY_LOGGERS", "library_log"]

LIBRARY_LOGGERS = ("canopen", "can")
"""The libraries whose log records a CLI routes (:func:`library_log`)."""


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
