"""What the bridge streams: a drive table's per-tick targets in counts.

Read from a generated ``drive_table.h`` with the code generator's validating
reader (``msic_codegen.header.reader.read_header``), or built from a profile (tests,
benchmarks).  Target k is the playback's ``position_counts[k]``.  A header also says
which crane it was designed for (:func:`table_plant`): the stream simulates that one.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from msic.core.profile import Profile
from msic.errors import InputError, TableError, check_positive
from msic.plant.model.spec import DEFAULT_H_OVER_W, DEFAULT_L_OVER_H
from msic.types import IntArray

if TYPE_CHECKING:
    from msic_codegen.spec.table import DriveTable

__all__ = ["INT32", "PLANT_SOURCES", "StreamTable", "TablePlant", "load_table",
           "table_from_profile", "table_from_ticks", "table_plant"]

INT32 = (-(2**31), 2**31 - 1)
PLANT_SOURCES = {
    "table": "the header's PLANT_H_OVER_W / PLANT_L_OVER_H (the crane its bounds hold on)",
    "options": "the header's recorded options (--h-over-w / --l-over-h)",
    "default": "the default crane (the paper's Table 1: h/W 0.1, l/H 3)",
}
"""Where a table's crane comes from, in the order looked for (``default``: the header
records none, as a table of bare ``--freqs`` or of the default crane)."""


@dataclass(frozen=True)
class TablePlant:
    """The crane a table was designed for: the paper's ratios h/W, l/H and where they were
    read (a key of :data:`PLANT_SOURCES`)."""

    h_over_w: float = DEFAULT_H_OVER_W
    l_over_h: float = DEFAULT_L_OVER_H
    source: str = "default"

    def to_json(self) -> dict[str, Any]:
        """The crane as the stream's JSON names it.

        Returns
        -------
        dict
            ``h_over_w``, ``l_over_h``, ``source``.
        """
        return {"h_over_w": self.h_over_w, "l_over_h": self.l_over_h, "source": self.source}


def table_plant(tab: DriveTable, text: str) -> TablePlant:
    """The crane a parsed header was designed for.

    Its ``PLANT_H_OVER_W`` / ``PLANT_L_OVER_H`` macros when present (a table with bounds),
    else the ``--h-over-w`` / ``--l-over-h`` of its recorded options line (a schedule;
    the other ratio the default), else the default crane.

    Parameters
    ----------
    tab : DriveTable
        The table (``msic_codegen.header.reader.parse_header`` of ``text``).
    text : str
        The header's text (for the recorded options line).

    Returns
    -------
    TablePlant

    Raises
    ------
    TableError
        An options line msic-codegen does not write, or a ratio that is not a number.
    """
    if tab.plant_h_over_w > 0 and tab.plant_l_over_h > 0:
        return TablePlant(float(tab.plant_h_over_w), float(tab.plant_l_over_h), "table")
    from msic_codegen.design.regenerate import parse_options

    opts = parse_options(text)
    ratios = {name: opts[name] for name in ("--h-over-w", "--l-over-h") if name in opts}
    if not ratios:
        return TablePlant()
    try:
        got = {name: float(value) for name, value in ratios.items()}
    except ValueError:
        raise TableError("header", "<text>", "a ratio h/W, l/H as msic-codegen records it",
                         " ".join(f"{k} {v[:40]}" for k, v in ratios.items())) from None
    return TablePlant(got.get("--h-over-w", DEFAULT_H_OVER_W),
                      got.get("--l-over-h", DEFAULT_L_OVER_H), "options")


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
    plant: TablePlant | None = None
    """The crane the table was designed for (None: not read from a header)."""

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
        Its targets, rate, scale, limits, modes and crane (:func:`table_plant`).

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
    from msic_codegen.header.reader import header_text, read_header

    try:
        dt = read_header(p)
        plant = table_plant(dt, header_text(p))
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
                       pb.profile(), plant)


def _opt_float(v: object) -> float | None:
    return None if v is None else float(v)  # type: ignore[arg-type]
