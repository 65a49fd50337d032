"""The drive table: what the header holds, its tick-by-tick playback and its CRC.

A :class:`DriveTable` is built from a :class:`msic.grid.tick_timing.QuantizedDesign`
(:func:`build_table`) or read back from a header (:mod:`msic_codegen.header.reader`); both
give the same object, so the playback below is the reference the C routine is
checked against, tick for tick.

Playback (per tick k = 0..ticks_total; setpoint k is the state at the start of
tick k, ``accel[k]`` is held over [k, k+1), the last one is 0):

- ``int32`` tables (drive counts): exact integer state ``v`` (1/Q count/tick)
  and ``x2`` (1/(2Q) count): ``x2 += 2 v + a; v += a``, computed here as
  cumulative sums of the exact integer increments (numpy int64, no overflow by
  construction, see :func:`msic_codegen.encoding.counts.encode_counts`), setpoint
  ``floor((x2 + Q) / (2Q))``;
- ``float`` tables (IEEE double): ``x += (v + 0.5 a h) h; v += a h`` with
  ``h = 1 / rate``, the same operations in the same order as the C routine
  (numpy's cumsum adds sequentially), so the two agree to the last bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from msic.core.design import DesignModes, design_modes
from msic.core.modal import modal_state
from msic.core.profile import Profile
from msic.errors import DesignError, InputError
from msic.grid.tick_timing import MAX_PLAYBACK_TICKS, QuantizedDesign, TickTiming
from msic.types import FloatArray, IntArray
from msic_codegen.encoding.counts import INT32_MAX, CountsEncoding
from msic_codegen.encoding.crc import crc_of_items
from msic_codegen.planner.schedule import ScheduleTables
from msic_codegen.planner.stages import VLIM_SHIFT, StageTables
from msic_codegen.spec.version import __version__

__all__ = ["MAX_SAMPLES", "DriveTable", "Playback", "SampleTables", "bound_items",
           "build_table", "replace_table"]

MAX_SAMPLES = 2_000_000
"""Per-tick tables beyond this many setpoints are refused (header of hundreds of MB)."""


@dataclass(frozen=True, eq=False)
class Playback:
    """The table played at its rate: arrays per tick k = 0..ticks_total.

    ``position`` m, ``velocity`` m/s, ``accel`` m/s^2 (held over tick k..k+1),
    ``position_counts`` the integer setpoint (int32 tables: identical to the C
    routine; float tables: the nearest count of the float position, no C
    counterpart).  ``raw_*``: the state in table units (int64 for int32 tables:
    x2 in 1/(2Q) count, v in 1/Q count/tick, a in 1/Q count/tick^2).
    """

    t: FloatArray
    position: FloatArray
    velocity: FloatArray
    accel: FloatArray
    position_counts: IntArray
    raw_position: NDArray[Any]
    raw_velocity: NDArray[Any]
    raw_accel: NDArray[Any]

    def profile(self) -> Profile:
        """The held accelerations as a piecewise-constant profile on the tick grid.

        Only the ticks where the acceleration changes are kept as breakpoints (a
        repeated value adds no jump to Eq. 2), so the modal model costs O(steps).
        """
        a = self.accel[:-1]
        if a.size == 0:
            return Profile(self.t[:1].repeat(2), np.zeros(1))
        idx = np.concatenate(([0], np.flatnonzero(np.diff(a) != 0) + 1, [a.size]))
        return Profile(self.t[idx], a[idx[:-1]])


@dataclass(frozen=True, eq=False)
class SampleTables:
    """One setpoint per tick (cyclic synchronous position): position, velocity, accel.

    float tables: m, m/s, m/s^2 (or counts, counts/s, counts/s^2 with units
    'counts').  int32 tables: position in counts, velocity in 1/vel_div count/s,
    acceleration in 1/acc_div count/s^2 (feed-forward; the position is exact).
    """

    pos: NDArray[Any]
    vel: NDArray[Any]
    acc: NDArray[Any]
    vel_div: int = 1
    acc_div: int = 1


@dataclass(frozen=True, eq=False)
class DriveTable(TickTiming):
    """A drive table as written to (and read from) the header.

    ``freqs``/``zetas``: the system's modes (rad/s); ``virtual``: EI's extra
    design frequencies.  ``distance``: the distance the table moves, m (with
    counts, the requested distance rounded to whole counts).  ``step_ticks``:
    ticks per step (0 when the steps are unequal: ``quantize='round'``).
    ``accel_table``: the steps as stored (float table units, or int32 counts
    in 1/``q_scale`` count/tick^2).
    """

    prefix: str
    rate: int
    units: str
    counts_per_m: float
    dtype: str
    format: str
    quantize: str
    robust: str
    freqs: tuple[float, ...]
    zetas: tuple[float, ...]
    virtual: tuple[float, ...]
    virtual_zetas: tuple[float, ...]
    a_max: float
    v_max: float
    distance: float
    v_cruise: float
    step_lengths: tuple[int, ...]
    ticks_cruise: int
    accel_table: tuple[float, ...] | tuple[int, ...]
    q_scale: int = 0
    target_counts: int = 0
    j_max: float = 0.0
    """Jerk limit of the design, m/s^3 (0: none; only optimal tables have one)."""
    eta_max: float = 0.0
    theta_max: float = 0.0
    """Bounds on |eta| (m) and |theta| (rad) at every tick of the move (0: none)."""
    plant_h_over_w: float = 0.0
    plant_l_over_h: float = 0.0
    """The crane model (h/W, l/H of msic.plant.model.slosh_model) the bounds hold on."""
    samples: SampleTables | None = None
    stages: StageTables | None = None
    """The run-time planner's stages (``--distance-range``), or None."""
    schedule: ScheduleTables | None = None
    """Its operating points (``--schedule``), or None."""
    version: str = __version__
    _cache: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def scale(self) -> float:
        """Table position units per metre: counts_per_m for counts, 1 for si."""
        return self.counts_per_m if self.units == "counts" else 1.0

    @property
    def accel(self) -> tuple[float, ...]:
        """The m step amplitudes in m/s^2 (the int32 table's exact values, converted)."""
        if self.dtype == "int32":
            f = self.rate**2 / (self.q_scale * self.counts_per_m)
            return tuple(float(a) * f for a in self.accel_table)
        return tuple(float(a) / self.scale for a in self.accel_table)

    def design_modes(self) -> DesignModes:
        """The frequencies the steps were solved for (Eq. 6 rows), as the designer builds them."""
        return design_modes(self.freqs, self.zetas, "all" if self.robust == "zvd" else None,
                            self.virtual or None)

    # ---------------------------------------------------------------- playback
    def tick_accel(self) -> NDArray[Any]:
        """Acceleration held over each tick, in table units (length ticks_total)."""
        L = np.asarray(self.step_lengths, dtype=np.int64)
        dt = np.int64 if self.dtype == "int32" else np.float64
        a = np.asarray(self.accel_table, dtype=dt)
        return np.concatenate((np.repeat(a, L), np.zeros(self.ticks_cruise, dtype=dt),
                               np.repeat(-a, L)))

    def playback(self) -> Playback:
        """Every setpoint, vectorized (see the module docstring for the arithmetic)."""
        if "playback" in self._cache:
            return self._cache["playback"]
        n = self.ticks_total
        t = np.arange(n + 1) / self.rate
        a = self.tick_accel()
        if self.dtype == "int32":
            q = np.int64(self.q_scale)
            v = np.concatenate((np.zeros(1, np.int64), np.cumsum(a)))
            x2 = np.concatenate((np.zeros(1, np.int64), np.cumsum(2 * v[:-1] + a)))
            counts = np.floor_divide(x2 + q, 2 * q)
            f = 1.0 / (self.q_scale * self.counts_per_m)
            a_full = np.concatenate((a, np.zeros(1, np.int64)))
            pb = Playback(t, x2 * (0.5 * f), v * (f * self.rate), a_full * (f * self.rate**2),
                          counts, x2, v, a_full)
        else:
            h = 1.0 / self.rate
            v = np.concatenate(([0.0], np.cumsum(a * h)))
            x = np.concatenate(([0.0], np.cumsum((v[:-1] + 0.5 * a * h) * h)))
            a_full = np.concatenate((a, [0.0]))
            s = self.scale
            pos_counts = x * (self.counts_per_m / s)
            pb = Playback(t, x / s, v / s, a_full / s,
                          np.floor(pos_counts + 0.5).astype(np.int64), x, v, a_full)
        self._cache["playback"] = pb
        return pb

    def residual(self, freqs: Any = None, zetas: Any = None) -> tuple[FloatArray, FloatArray]:
        """(normalized, absolute) residual per mode after the move, through the modal model.

        Normalized: amplitude * w / v_cruise, the fraction of what an instant
        velocity step to v_cruise leaves (0: at rest, 1: unshaped).  Absolute:
        the amplitude per unit participation (p = 1), m.  Default: the table's modes.
        """
        w = np.asarray(self.freqs if freqs is None else freqs, dtype=float)
        z = (np.asarray(self.zetas, dtype=float) if freqs is None and zetas is None
             else (np.zeros_like(w) if zetas is None else np.broadcast_to(
                 np.asarray(zetas, dtype=float), w.shape)))
        st = modal_state(self.playback().profile(), w, z)
        amp = st.amplitude
        return amp * w / self.v_cruise, amp

    # ---------------------------------------------------------------- CRC
    def crc_items(self) -> list[tuple[str, str, Any]]:
        """What the CRC covers, in order: (kind, macro/array suffix, value).

        kinds: 'str' (int64 length, then the bytes), 'i64', 'f64' (IEEE bits),
        'a_i32', 'a_i64', 'a_f64' (arrays, element by element).  All little-endian, so
        the C routine (templates) reproduces it on any byte order.
        """
        items: list[tuple[str, str, Any]] = [
            ("str", "UNITS", self.units), ("str", "TYPE", self.dtype),
            ("str", "FORMAT", self.format), ("str", "QUANTIZE", self.quantize),
            ("str", "ROBUST", self.robust),
            ("i64", "RATE_HZ", self.rate), ("i64", "M", self.m),
            ("i64", "N_MODES", len(self.freqs)), ("i64", "N_FREQS", len(self.all_freqs)),
            ("i64", "STEP_TICKS", self.step_ticks), ("i64", "TICKS_ACCEL", self.ticks_accel),
            ("i64", "TICKS_CRUISE", self.ticks_cruise), ("i64", "TICKS_TOTAL", self.ticks_total),
            ("f64", "A_MAX", self.a_max), ("f64", "V_MAX", self.v_max),
            ("f64", "DISTANCE", self.distance), ("f64", "V_CRUISE", self.v_cruise),
            ("f64", "COUNTS_PER_M", self.counts_per_m),
            ("a_f64", "FREQS", self.all_freqs), ("a_f64", "ZETAS", self.all_zetas),
            ("a_i32", "STEP_LEN", self.step_lengths),
        ]
        if self.dtype == "int32":
            items += [("i64", "Q_SCALE", self.q_scale),
                      ("i64", "TARGET_COUNTS", self.target_counts),
                      ("a_i32", "ACCEL_Q", self.accel_table)]
        else:
            items += [("a_f64", "ACCEL", self.accel_table)]
        items += [("f64", name, value) for name, value, _ in bound_items(self)]
        if self.stages is not None:
            st = self.stages
            items += [("i64", "STAGES", len(st.ns)), ("i64", "DIST_MIN", st.dist_min),
                      ("i64", "DIST_MAX", st.dist_max), ("i64", "VLIM_SHIFT", VLIM_SHIFT),
                      ("a_i32", "STAGE_N", st.ns), ("a_i64", "STAGE_B", st.shapes),
                      ("a_i64", "STAGE_VLIM", st.vlim)]
        if self.schedule is not None:
            sc = self.schedule
            items += [("i64", "SCHED_NH", len(sc.h_q16)), ("i64", "SCHED_NL", len(sc.l_q16)),
                      ("i64", "SCHED_MODES", sc.n_modes), ("i64", "SCHED_DEFAULT", sc.default),
                      ("f64", "SCHED_RESIDUAL", sc.residual), ("a_i32", "SCHED_H_Q16", sc.h_q16),
                      ("a_i32", "SCHED_L_Q16", sc.l_q16),
                      ("a_i32", "SCHED_FIRST", self.stages.first if self.stages else ()),
                      ("a_f64", "SCHED_FREQS", sc.freqs), ("a_f64", "SCHED_ZETAS", sc.zetas)]
        if self.samples is not None:
            kind = "a_i32" if self.dtype == "int32" else "a_f64"
            if self.dtype == "int32":
                items += [("i64", "VEL_DIV", self.samples.vel_div),
                          ("i64", "ACC_DIV", self.samples.acc_div)]
            items += [(kind, "POS", self.samples.pos), (kind, "VEL", self.samples.vel),
                      (kind, "ACC", self.samples.acc)]
        return items

    @property
    def all_freqs(self) -> tuple[float, ...]:
        return self.freqs + self.virtual

    @property
    def all_zetas(self) -> tuple[float, ...]:
        return self.zetas + self.virtual_zetas

    def crc32(self) -> int:
        """CRC-32 (IEEE 802.3, as zlib) of :meth:`crc_items`' bytes."""
        if "crc" not in self._cache:
            self._cache["crc"] = crc_of_items(self.crc_items())
        return self._cache["crc"]


def bound_items(tab: DriveTable) -> list[tuple[str, float, str]]:
    """The design's bounds as (macro suffix, value, comment), in header and CRC order.

    Parameters
    ----------
    tab : DriveTable
        The table.

    Returns
    -------
    list of (str, float, str)
        Empty for a table without bounds.
    """
    out = [("J_MAX", tab.j_max, "jerk limit the table keeps, m/s^3 (every tick, rest to "
            "rest)")] if tab.j_max > 0 else []
    if tab.eta_max > 0 or tab.theta_max > 0:
        out += [("ETA_MAX", tab.eta_max, "|eta| (wall, m) at every tick of the move <= this; "
                 "0: none"),
                ("THETA_MAX", tab.theta_max, "|theta| (rad) at every tick of the move <= "
                 "this; 0: none"),
                ("PLANT_H_OVER_W", tab.plant_h_over_w, "the crane model they hold on: h/W"),
                ("PLANT_L_OVER_H", tab.plant_l_over_h, "and l/H")]
    return out


def _fixed_div(peak: float, limit: float = 2.0**30) -> int:
    """Largest power of two ``d`` with ``peak * d <= limit`` (at least 1)."""
    if peak <= 0:
        return 1
    d = 1
    while peak * d * 2 <= limit and d < 2**40:
        d *= 2
    return d


def _sample_tables(tab: DriveTable) -> SampleTables:
    pb = tab.playback()
    if tab.dtype == "int32":
        vel_cps = pb.raw_velocity.astype(float) * (tab.rate / tab.q_scale)
        acc_cps = pb.raw_accel.astype(float) * (tab.rate**2 / tab.q_scale)
        vd = _fixed_div(float(np.max(np.abs(vel_cps))))
        ad = _fixed_div(float(np.max(np.abs(acc_cps))))
        return SampleTables(pb.position_counts.astype(np.int32),
                            np.rint(vel_cps * vd).astype(np.int32),
                            np.rint(acc_cps * ad).astype(np.int32), vd, ad)
    return SampleTables(pb.raw_position.copy(), pb.raw_velocity.copy(), pb.raw_accel.copy())


def build_table(qd: QuantizedDesign, *, units: str = "si", dtype: str = "float",
                fmt: str = "steps", prefix: str = "msic", robust: str = "zv",
                counts_per_m: float = 1e6, encoding: CountsEncoding | None = None,
                accel_table: tuple[float, ...] | None = None) -> DriveTable:
    """The drive table of a quantized design.

    Parameters
    ----------
    qd : QuantizedDesign
        The move on the tick grid.
    units, dtype, fmt, prefix, robust : str
        Choices of :mod:`msic_codegen.spec.choices`; the name prefix; the robust variant.
    counts_per_m : float
        Counts per metre.
    encoding : CountsEncoding, optional
        The integer steps (required for int32).
    accel_table : tuple of float, optional
        A float table's steps as stored, in table units (a header read back,
        :mod:`msic_codegen.design.regenerate`), instead of ``qd.amplitudes`` converted: a
        conversion there and back may not give the stored digits.

    Returns
    -------
    DriveTable
        With per-tick tables when ``fmt`` asks for them.

    Raises
    ------
    MsicError
        int32 without an encoding (InputError); a move too long to play or tabulate,
        positions beyond int32 / int64 (DesignError).
    """
    dm = qd.modes
    nm = dm.n_modes
    w = tuple(float(x) for x in dm.freqs)
    z = tuple(float(x) for x in dm.zetas)
    if dtype == "int32":
        if encoding is None:
            raise InputError("encoding", None, "a CountsEncoding for int32 tables")
        acc_tab: tuple[float, ...] | tuple[int, ...] = tuple(int(a) for a in encoding.accel_q)
        q, p = encoding.q_scale, encoding.target_counts
        v_cruise = (p / counts_per_m) * qd.rate / (qd.ticks_accel + qd.ticks_cruise) \
            if qd.ends_exactly else float(
                np.dot(encoding.accel_q, qd.step_lengths)) * qd.rate / (q * counts_per_m)
    else:
        s = counts_per_m if units == "counts" else 1.0
        acc_tab = tuple(float(a) * s for a in qd.amplitudes) if accel_table is None else \
            tuple(float(a) for a in accel_table)
        q, p = 0, int(round(qd.distance * counts_per_m))
        v_cruise = qd.v_cruise
    tab = DriveTable(prefix, qd.rate, units, float(counts_per_m), dtype, fmt, qd.quantize,
                     robust, w[:nm], z[:nm], w[nm:], z[nm:], qd.a_max, qd.v_max, qd.distance,
                     float(v_cruise), tuple(qd.step_lengths), qd.ticks_cruise, acc_tab, q, p,
                     j_max=qd.j_max)
    if tab.ticks_total > MAX_PLAYBACK_TICKS:
        raise DesignError("rate", qd.rate, f"a rate at which the move takes at most "
                          f"{MAX_PLAYBACK_TICKS} ticks", f"this one takes {tab.ticks_total}")
    if dtype == "int32":
        pb = tab.playback()
        if np.max(np.abs(pb.position_counts)) > INT32_MAX:
            raise DesignError("counts_per_m", counts_per_m, "a scale at which every position "
                              "setpoint fits int32")
        if np.max(np.abs(pb.raw_position)) >= 2**62:
            raise DesignError("counts_per_m", counts_per_m, "a scale at which the integer "
                              "position fits int64 with headroom")
    if fmt in ("samples", "both"):
        if tab.ticks_total + 1 > MAX_SAMPLES:
            raise DesignError("format", fmt, f"steps, or a move of at most {MAX_SAMPLES} ticks "
                              "for per-tick tables", f"this one has {tab.ticks_total + 1}")
        tab = DriveTable(**{**_fields(tab), "samples": _sample_tables(tab)})
    return tab


def _fields(tab: DriveTable) -> dict[str, Any]:
    return {k: getattr(tab, k) for k in tab.__dataclass_fields__ if k != "_cache"}


def replace_table(tab: DriveTable, **changes: Any) -> DriveTable:
    """A copy with some fields changed (fresh playback/CRC caches).

    Parameters
    ----------
    tab : DriveTable
        The table.
    **changes : Any
        Field values to replace.

    Returns
    -------
    DriveTable
    """
    return DriveTable(**{**_fields(tab), **changes})
