"""A growing CSV, read as it grows: an external sensor's live log.

The first line names the columns; each later line is one sample: its time on
the logger's own clock (any origin, seconds) and the values.  Only complete
lines are taken (a logger mid-write leaves a partial last line: it is read when
its newline comes); each read parses just what was appended since the last.
"""

from __future__ import annotations

import io
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from msic.errors import InputError

__all__ = ["CsvTail"]


class CsvTail:
    """The columns ``time`` and ``columns`` of the CSV at ``path``, read incrementally.

    Parameters
    ----------
    path : str or Path
    time : str
        The time column's name (logger seconds).
    columns : tuple of str, optional
        The signals' columns [every column but ``time``].

    Raises
    ------
    InputError
        No such file, no header, or a column the header lacks (the error lists those it has).
    """

    def __init__(self, path: str | Path, time: str = "t",
                 columns: tuple[str, ...] | None = None) -> None:
        self.path = Path(path)
        try:
            with open(self.path, encoding="ascii", errors="replace") as f:
                header = f.readline()
        except OSError as exc:
            raise InputError("csv", str(path), f"a readable CSV log ({exc.strerror})") from None
        if not header.endswith("\n"):
            raise InputError("csv", str(path), "a CSV whose first line names its columns")
        names = [c.strip() for c in header.strip().split(",")]
        if columns is None or not columns:
            columns = tuple(c for c in names if c != time)
            if not columns:
                raise InputError("csv", str(path), f"a signal column besides {time!r}")
        for c in (time, *columns):
            if c not in names:
                raise InputError("csv column", c, f"one of the log's columns {names}")
        self.names = tuple(columns)
        self._cols = [names.index(time)] + [names.index(c) for c in columns]
        self._width = len(names)
        self._pos = len(header.encode("ascii", errors="replace"))
        self._line = 2
        self._t: list[np.ndarray] = []
        self._y: list[np.ndarray] = []
        self._cache: tuple[np.ndarray, np.ndarray] | None = None

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """Every complete sample so far: times (n,) and signals (S, n).

        Raises
        ------
        InputError
            A line that is not numbers in every column (named by its line number), or
            times that do not increase.
        """
        with open(self.path, "rb") as f:
            f.seek(self._pos)
            chunk = f.read()
        end = chunk.rfind(b"\n")
        if end >= 0:
            text = chunk[:end + 1].decode("ascii", errors="replace")
            self._pos += end + 1
            lines = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
            first = self._line
            self._line += text.count("\n")
            if lines:
                try:
                    a = np.loadtxt(io.StringIO("\n".join(lines)), delimiter=",", ndmin=2,
                                   usecols=self._cols)
                except ValueError as exc:
                    raise InputError("csv", f"{self.path}, lines {first}..{self._line - 1}",
                                     f"{self._width} comma-separated numbers a line ({exc})") \
                        from None
                if not np.all(np.isfinite(a)):
                    raise InputError("csv", f"{self.path}, lines {first}..{self._line - 1}",
                                     "finite numbers")
                self._t.append(a[:, 0])
                self._y.append(a[:, 1:].T)
                self._cache = None
        if self._cache is None:
            t = np.concatenate(self._t) if self._t else np.zeros(0)
            y = np.hstack(self._y) if self._y else np.zeros((len(self.names), 0))
            if np.any(np.diff(t) <= 0):
                i = int(np.flatnonzero(np.diff(t) <= 0)[0])
                a, b = _distinct(float(t[i + 1]), float(t[i]))
                raise InputError("csv time", f"{a} after {b} (sample {i + 2})",
                                 "strictly increasing times")
            self._cache = (t, y)
        return self._cache

    def wait_until(self, t_log: float, timeout: float, sleep: float = 0.005,
                   abort: Callable[[], bool] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Read until the log holds a sample at or after logger time ``t_log``.

        Returns early, with what there is, once ``abort()`` is true (a session stopping
        does not wait out the timeout).

        Raises
        ------
        TimeoutError
            Not within ``timeout`` seconds (the message says how far the log got).
        """
        deadline = time.monotonic() + timeout
        while True:
            t, y = self.read()
            if (t.size and t[-1] >= t_log) or (abort is not None and abort()):
                return t, y
            if time.monotonic() > deadline:
                last = f"{t[-1]:.6f}" if t.size else "no sample"
                raise TimeoutError(f"the CSV log {self.path} did not reach t={t_log:.6f} s "
                                   f"within {timeout:g} s (its last sample: {last}): is the "
                                   "logger still writing?")
            time.sleep(sleep)


def _distinct(a: float, b: float) -> tuple[str, str]:
    """Two times with as many digits as tell them apart (``%g`` shows 1.79771e+09 for both
    of two Unix times a millisecond apart)."""
    for digits in range(6, 18):
        sa, sb = f"{a:.{digits}g}", f"{b:.{digits}g}"
        if sa != sb:
            return sa, sb
    return sa, sb
