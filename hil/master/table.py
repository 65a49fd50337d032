"""What the bridge streams: a drive table's per-tick targets in counts.

Read from a generated ``drive_table.h`` with the code generator's validating
reader (``msic_codegen.header.reader.read_header``), or built from a profile (tests,
benchmarks).  Target k is the playback's ``position_counts[k]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from msic.core.profile import Profile
from msic.errors import InputError, TableError, check_positive
from msic.types import IntArray

__all__ = ["INT32", "StreamTable", "load_table", "table_from_profile", "table_from_ticks"]

INT32 = (-(2**31), 2**31 - 1)


@dataclass(frozen=True)
class StreamTable:
    """Targets (counts) at ``rate``, with the table's limits and modes where known.

    Raises
    ------
    InputError
        A rate or scale that is not positive.
    TableError
        Targets that are not a non-empty 1-D array fitting int32.
    """

    rate: float
    counts_per_m: float
    position_counts: IntArray
    a_max: float | None = None
    v_max: float | None = None
    freqs: tuple[float, ...] | None = None
    source: str = ""
    profile: Profile | None = None
    """The table's own tick-held acceleration (before rounding to counts), if known."""

    def __post_init__(self) -> None:
        check_positive("rate", self.rate, "Hz")
        check_positive("counts_per_m", self.counts_per_m, "counts/m")
        c = np.asarray(self.position_counts)
        if c.ndim != 1 or c.size < 1:
            raise TableError("position_counts", c.shape, "a non-empty 1-D array")
        if c.min() < INT32[0] or c.max() > INT32[1]:
            raise TableError("position_counts", int(np.max(np.abs(c))),
                              "targets that fit the setpoint frame's int32")
        object.__setattr__(self, "position_counts", c.astype(np.int64))

    @property
    def ticks_total(self) -> int:
        """Index of the last tick (the table has ticks_total + 1 targets)."""
        return int(self.position_counts.size - 1)

    @property
    def period(self) -> float:
        """Seconds per tick."""
        return 1.0 / self.rate


def table_from_profile(profile: Profile, rate: float = 1000.0, counts_per_m: float = 1e6,
                       a_max: float | None = None, v_max: float | None = None,
                       source: str = "profile") -> StreamTable:
    """Targets round(x(k / rate) * counts_per_m), k = 0 .. ceil(duration * rate).

    Parameters
    ----------
    profile : Profile
        The motion.
    rate, counts_per_m : float
        Ticks per second, position scale.
    a_max, v_max : float, optional
        The table's limits, recorded.
    source : str
        Where it came from.

    Returns
    -------
    StreamTable
        The sampled table (its profile kept).
    """
    n = int(np.ceil(profile.duration * rate - 1e-9))
    t = profile.t[0] + np.arange(n + 1) / rate
    counts = np.rint(profile.position(t) * counts_per_m).astype(np.int64)
    return StreamTable(rate, counts_per_m, counts, a_max, v_max, None, source, profile)


def table_from_ticks(accel: ArrayLike, rate: float, counts_per_m: float,
                     source: str = "ticks") -> StreamTable:
    """Targets under which the drive's axis has acceleration ``accel[k]`` on tick k + 1.

    The drive steps its axis with the second difference of its targets
    (:func:`msic_hil.sim.residual.axis_accel`), so targets sampled from a continuous
    profile (:func:`table_from_profile`) play each acceleration change spread over
    two ticks, half a tick late.  Here the targets are the double sum instead
    (v_k = v_(k-1) + a_k T, x_k = x_(k-1) + v_k T, from rest at x_0 = 0), rounded
    to counts: each tick's acceleration is played as given (to the rounding).

    Parameters
    ----------
    accel : array_like
        m/s^2 per tick.
    rate, counts_per_m : float
        Ticks per second, position scale.
    source : str
        Where it came from.

    Returns
    -------
    StreamTable
        ``accel.size + 1`` targets, the first 0.
    """
    a = np.asarray(accel, dtype=np.longdouble)
    v = np.cumsum(a) / rate
    x = np.concatenate(([0.0], np.cumsum(v) / rate))
    counts = np.rint(np.asarray(x * counts_per_m, dtype=float)).astype(np.int64)
    return StreamTable(rate, counts_per_m, counts, source=source)


def load_table(path: str | Path) -> StreamTable:
    """The table in a header written by ``msic-codegen`` (read by its validating reader).

    Parameters
    ----------
    path : str or Path
        A ``drive_table.h``.

    Returns
    -------
    StreamTable
        Its targets, rate, scale, limits and modes.

    Raises
    ------
    InputError
        No such file.
    TableError
        A header the reader refuses, or without a positive position scale.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError("table", str(p), "an existing drive_table.h written by msic-codegen")
    from msic_codegen.header.reader import read_header

    try:
        dt = read_header(p)
    except TableError as exc:      # the reader's own: its hint says what is wrong
        raise TableError("table", str(p), "a complete, unmodified msic-codegen header",
                          f"{exc.value}: {exc.hint}") from None
    pb = dt.playback()
    cpm = float(getattr(dt, "counts_per_m", None) or 0.0)
    if not cpm > 0:
        raise TableError("counts_per_m", cpm, "a positive position scale in the header")
    freqs = getattr(dt, "freqs", None)
    return StreamTable(float(dt.rate), cpm, np.asarray(pb.position_counts, dtype=np.int64),
                       _opt_float(getattr(dt, "a_max", None)),
                       _opt_float(getattr(dt, "v_max", None)),
                       None if freqs is None else tuple(float(f) for f in freqs), str(p),
                       pb.profile())


def _opt_float(v: object) -> float | None:
    return None if v is None else float(v)  # type: ignore[arg-type]
