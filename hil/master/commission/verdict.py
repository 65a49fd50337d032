"""A table judged against a drive's own word: its modes, units and limits.

:func:`judge_table` is pure: the mode a table would run in (CSP, else IP, chosen from
0x6502), its counts per metre against the position factor group, and a row per limit
(the drive's value, the table's, the margin); :func:`check_table_against_drive` refuses
a verdict that fails, naming the object and both values, before anything moves.  Both
``msic-hil probe`` and the bridge's start-up
(:meth:`msic_hil.master.commission.link.DriveLink.check_table`) use them.  Velocities and
accelerations are compared in the table's counts per second
(and per second squared): CiA 402's velocity and acceleration units with their factors at
1, as the position unit per second.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from msic.errors import BusError, InputError, TableError
from msic_hil.master.commission.facts import DriveFacts, mode_names
from msic_hil.master.commission.table import StreamTable
from msic_hil.protocol.accel_guard import H_MAX, ROUNDING

__all__ = ["PROBE_MODES", "LimitRow", "TablePeaks", "TableVerdict",
           "check_table_against_drive", "judge_table", "table_peaks"]

PROBE_MODES = {"csp": 7, "ip": 6}
"""Stream modes and their 0x6502 bit (cyclic synchronous position, interpolated position)."""
_QUANTITY = {"0x607F": "velocity", "0x60C5": "acceleration", "0x60C6": "deceleration",
             "0x6080": "motor speed", "0x2011": "velocity", "0x2010": "acceleration"}
_REL = 1e-9
"""Relative slack of a limit test: a table designed at the limit is at it, not over."""


# ---- the table --------------------------------------------------------------------------
@dataclass(frozen=True)
class TablePeaks:
    """A table's extremes in counts: peak velocity, acceleration (speeding up),
    deceleration (slowing down), and its travel from its first target."""

    velocity: float
    accel: float
    decel: float
    low: int
    high: int
    source: str
    """"profile" (the table's own held accelerations) or "counts" (windowed estimate)."""


def table_peaks(table: StreamTable) -> TablePeaks:
    """The peaks of ``table``, in counts/s and counts/s^2.

    From the table's own tick-held acceleration where it has it (a header's playback),
    else from its counts: the velocity less a count per tick of rounding, the
    acceleration as the drive's windowed guard sees it (:mod:`msic_hil.protocol.accel_guard`:
    a lower bound, exact for sustained accelerations).

    Parameters
    ----------
    table : StreamTable

    Returns
    -------
    TablePeaks
    """
    c = np.asarray(table.position_counts, dtype=float)
    rel = c - c[0]
    low, high = int(rel.min()), int(rel.max())
    scale = _profile_scale(table)
    if scale is not None and table.profile is not None:
        p = table.profile
        v, a = np.asarray(p.v_edges), np.asarray(p.a)
        up = (a * v[:-1] > 0) | (a * v[1:] > 0)
        down = (a * v[:-1] < 0) | (a * v[1:] < 0)
        return TablePeaks(float(np.abs(v).max()) * scale,
                          float(np.abs(a[up]).max(initial=0.0)) * scale,
                          float(np.abs(a[down]).max(initial=0.0)) * scale, low, high,
                          "profile")
    rate = table.rate
    vel = max(float(np.abs(np.diff(c)).max(initial=0.0)) * rate - rate, 0.0)
    y = np.concatenate(([c[0], c[0]], c, np.full(min(H_MAX, c.size), c[-1])))
    acc = dec = 0.0
    h = 1
    while h <= H_MAX and 2 * h < y.size:
        d = y[2 * h:] - 2 * y[h:-h] + y[:-2 * h]
        s = y[2 * h:] - y[:-2 * h]
        est = (np.abs(d) - ROUNDING) / (h * h) * rate * rate
        acc = max(acc, float(est[d * s >= 0].max(initial=0.0)))
        dec = max(dec, float(est[d * s <= 0].max(initial=0.0)))
        h *= 2
    return TablePeaks(vel, acc, dec, low, high, "counts")


def _profile_scale(table: StreamTable) -> float | None:
    """Counts per profile unit (the profile in m, or already in counts), None: no match."""
    p = table.profile
    if p is None:
        return None
    c = table.position_counts
    travel, counts = p.x_end - p.x0, float(c[-1] - c[0])
    for scale in (table.counts_per_m, 1.0):
        if counts and abs(travel * scale - counts) <= 2.0:
            return scale
    return None


# ---- the verdict ------------------------------------------------------------------------
@dataclass(frozen=True)
class LimitRow:
    """One limit of the drive against the table (ok None: reported, not checked)."""

    object: str
    name: str
    drive: Any
    table: Any
    unit: str
    margin: float | None
    ok: bool | None
    note: str = ""

    def to_json(self) -> dict[str, Any]:
        return {"object": self.object, "name": self.name, "drive": _jsonable(self.drive),
                "table": _jsonable(self.table), "unit": self.unit,
                "margin": _jsonable(self.margin), "ok": self.ok, "note": self.note}


@dataclass(frozen=True)
class TableVerdict:
    """How (and whether) a table runs on a drive."""

    mode: str | None
    """"csp" or "ip"; None: the drive offers neither (or not the one asked for)."""
    modes: int
    """0x6502 as read."""
    asked: str | None
    counts_per_m: float
    counts_per_m_from: str
    counts_per_rev: float | None
    rows: tuple[LimitRow, ...]

    @property
    def ok(self) -> bool:
        return self.mode is not None and all(r.ok is not False for r in self.rows)

    def to_json(self) -> dict[str, Any]:
        return {"mode": self.mode, "counts_per_m": self.counts_per_m,
                "counts_per_m_from": self.counts_per_m_from,
                "counts_per_motor_rev": self.counts_per_rev,
                "rows": [r.to_json() for r in self.rows], "ok": self.ok}


def _jsonable(v: Any) -> Any:
    if isinstance(v, tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _mode(modes: int, asked: str | None) -> str | None:
    offered = [m for m, bit in PROBE_MODES.items() if modes >> bit & 1]
    if asked is not None:
        return asked if asked in offered else None
    return offered[0] if offered else None


def _row(obj: str, name: str, drive: float | None, table: float, unit: str,
         note: str = "") -> LimitRow | None:
    """A ceiling: ok while the table's value is at most the drive's."""
    if drive is None:
        return None
    return LimitRow(obj, name, drive, table, unit, drive - table,
                    table <= drive * (1 + _REL) + 1e-6, note)


def _counts_per_m(facts: DriveFacts, table: StreamTable, counts_per_m: float | None,
                  feed: float | None) -> tuple[float, str, float | None, list[LimitRow]]:
    per_rev, src = facts.units.counts_per_rev()
    rows: list[LimitRow] = []
    derived = None
    if feed is not None:
        if not (feed > 0 and math.isfinite(feed)):
            raise InputError("feed", feed, "metres of travel per motor revolution, > 0")
        if per_rev is None:
            raise InputError("feed", feed, f"a drive with a position factor group to apply "
                             f"it to; drive {facts.node} serves {src}: give --counts-per-m")
        derived = per_rev / feed
    if counts_per_m is not None and not (counts_per_m > 0 and math.isfinite(counts_per_m)):
        raise InputError("counts-per-m", counts_per_m, "a positive, finite scale, counts/m")
    ref, how = (derived, f"{src} with --feed {feed:g} m/rev") if derived is not None else \
        (counts_per_m, "--counts-per-m") if counts_per_m is not None else (None, "")
    if derived is not None and counts_per_m is not None:
        rows.append(LimitRow("--counts-per-m", "counts per metre given", derived,
                             counts_per_m, "counts/m", None,
                             math.isclose(derived, counts_per_m, rel_tol=1e-6), how))
    if ref is None:
        return table.counts_per_m, "the table (unchecked: give --feed or --counts-per-m)", \
            per_rev, rows
    rows.append(LimitRow("counts_per_m", "the table's counts per metre", ref,
                         table.counts_per_m, "counts/m", None,
                         math.isclose(ref, table.counts_per_m, rel_tol=1e-6), how))
    return ref, how, per_rev, rows


def judge_table(facts: DriveFacts, table: StreamTable, counts_per_m: float | None = None,
                feed: float | None = None, mode: str | None = None) -> TableVerdict:
    """How ``table`` would run on the drive ``facts`` describe, limit by limit.

    Parameters
    ----------
    facts : DriveFacts
        What the drive said.
    table : StreamTable
        The table.
    counts_per_m : float, optional
        The user's scale of the drive (``--counts-per-m``), checked against the derived
        one and the table's.
    feed : float, optional
        Metres of travel per motor revolution (``--feed``): with the factor group, the
        drive's counts per metre.
    mode : {"csp", "ip"}, optional
        Forced [CSP where offered, else IP].

    Returns
    -------
    TableVerdict

    Raises
    ------
    InputError
        A feed or scale that is not positive, a feed with no factor group, an unknown mode.
    """
    if mode is not None and mode not in PROBE_MODES:
        raise InputError("mode", mode, "one of " + ", ".join(PROBE_MODES))
    cpm, how, per_rev, rows = _counts_per_m(facts, table, counts_per_m, feed)
    pk, lim = table_peaks(table), facts.limits
    here = facts.position if facts.position is not None else int(table.position_counts[0])
    lo, hi = here + pk.low, here + pk.high
    if lim.position_min is not None and lim.position_max is not None:
        if lim.position_min >= lim.position_max:
            rows.append(LimitRow("0x607D", "software position limits",
                                 (lim.position_min, lim.position_max), (lo, hi), "counts",
                                 None, None, "disabled (min >= max)"))
        else:
            margin = min(lim.position_max - hi, lo - lim.position_min)
            rows.append(LimitRow("0x607D", "software position limits",
                                 (lim.position_min, lim.position_max), (lo, hi), "counts",
                                 margin, margin >= 0, f"travel from the position {here}"))
    rpm = None if per_rev is None else pk.velocity / per_rev * 60.0
    rows += [r for r in (
        _row("0x607F", "max profile velocity", lim.max_profile_velocity, pk.velocity,
             "counts/s"),
        _row("0x60C5", "max acceleration", lim.max_acceleration, pk.accel, "counts/s^2"),
        _row("0x60C6", "max deceleration", lim.max_deceleration, pk.decel, "counts/s^2"))
        if r is not None]
    if lim.max_motor_speed is not None:
        rows.append(_row("0x6080", "max motor speed", lim.max_motor_speed, rpm, "rpm")
                    if rpm is not None else
                    LimitRow("0x6080", "max motor speed", lim.max_motor_speed, None, "rpm",
                             None, None, "unchecked: no counts per motor revolution"))
    if facts.msic is not None:
        rows += [r for r in (
            _row("0x2011", "drive velocity limit", facts.msic.velocity, pk.velocity,
                 "counts/s"),
            _row("0x2010", "drive acceleration limit", facts.msic.accel,
                 max(pk.accel, pk.decel), "counts/s^2")) if r is not None]
    if lim.following_window is not None:
        rows.append(LimitRow("0x6065", "following error window", lim.following_window,
                             None, "counts", None, None, "the end must be within it"))
    if lim.quick_stop_decel is not None:
        t = pk.velocity / lim.quick_stop_decel if lim.quick_stop_decel > 0 else math.inf
        rows.append(LimitRow("0x6085", "quick stop deceleration", lim.quick_stop_decel,
                             None, "counts/s^2", None, None, "a quick stop from the peak "
                             f"velocity {pk.velocity:.0f} counts/s takes {t:.3g} s"))
    if facts.units.polarity:
        rows.append(LimitRow("0x607E", "polarity", facts.units.polarity, None, "", None,
                             None, "position reversed (bit 7): positive targets move the "
                             "axis the other way" if facts.units.polarity & 0x80 else
                             "velocity reversed (bit 6)"))
    return TableVerdict(_mode(facts.modes, mode), facts.modes, mode, cpm, how, per_rev,
                        tuple(rows))


def check_table_against_drive(verdict: TableVerdict, node: int | None = None) -> None:
    """Refuse a table the verdict says cannot run, before anything moves.

    Parameters
    ----------
    verdict : TableVerdict
        From :func:`judge_table`.
    node : int, optional
        The drive, for the message.

    Raises
    ------
    BusError
        The drive offers neither CSP nor IP (or not the mode asked for), naming 0x6502.
    InputError
        ``--counts-per-m`` against the scale the factor group and ``--feed`` give.
    TableError
        The table's scale or a peak beyond the drive's limit: the object, both values.
    """
    who = "the drive" if node is None else f"drive {node}"
    if verdict.mode is None:
        names = ", ".join(mode_names(verdict.modes)) or "none"
        want = f"bit {PROBE_MODES[verdict.asked]} ({verdict.asked})" if verdict.asked else \
            "bit 7 (csp) or bit 6 (ip)"
        raise BusError("0x6502", f"0x{verdict.modes:08X} ({names})",
                       f"{who} offering {want}: cyclic synchronous or interpolated position")
    for r in verdict.rows:
        if r.ok is not False:
            continue
        if r.object == "--counts-per-m":
            raise InputError("counts-per-m", f"{r.table:.9g}", f"{who}'s {r.drive:.9g} counts/m "
                             f"({r.note})")
        if r.object == "counts_per_m":
            raise TableError("table", f"{r.table:.9g} counts/m",
                             f"{who}'s {r.drive:.9g} counts/m ({r.note})")
        if r.object == "0x607D":
            raise TableError("table", f"travel {r.table[0]}..{r.table[1]} counts",
                             f"within {who}'s 0x607D software position limits "
                             f"{r.drive[0]}..{r.drive[1]} counts")
        raise TableError("table", f"peak {_QUANTITY.get(r.object, r.name)} {r.table:.0f} "
                         f"{r.unit}",
                         f"at most {who}'s limit {r.drive} {r.unit} ({r.object} {r.name})")
