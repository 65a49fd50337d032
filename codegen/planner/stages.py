"""The run-time distance planner in drive counts: stored integer stages, exact plans, playback.

The stages of :mod:`msic.grid.stages` are stored as int64 shapes ``b_jk`` (step k
of stage j, k = 1..m, each held ``n_j`` ticks).  A move of D counts (either
sign, ``DIST_MIN <= |D| <= DIST_MAX``) on stage j with ``N`` ticks of
accelerate + cruise is, with ``B_j = n_j sum_k b_jk`` and the move's own unit
``Q = N B_j``:

- accelerations ``a_k = b_jk D`` in 1/Q count/tick^2 (exact integers, so the
  stage's zero-vibration shape is kept to the last unit whatever D);
- end velocity ``B_j D / Q = D / N`` count/tick, end position exactly D counts
  (``x2 = 2 D Q`` in 1/(2Q) count: the deceleration is the negated stage).

The plan (:func:`plan_counts`, mirrored by the C ``<p>_plan``) takes each stage's
fewest ticks ``N = max(m n_j, ceil(|D| 2^VLIM_SHIFT / VLIM_j))``, ``VLIM_j`` the
stage's velocity limit in ``2^-VLIM_SHIFT`` count/tick, floored from the exact
rational ``min(v_max / rho_j, a_max B_j / max|b_j|)`` (``rho_j``: peak velocity
over end velocity), and the stage with the fewest ticks in all (the first on a tie).
No step ever exceeds ``a_max`` nor any velocity ``v_max``.

Playback (:func:`play_counts`, mirrored by ``<p>_move_next``) is the table
player's ``x2 += 2 v + a; v += a`` in mixed radix (whole counts and a remainder
below Q), so the drive does no division per tick; the setpoint is the nearest
count ``floor((x2 + Q) / (2 Q))``.

Pure functions and frozen dataclasses; nothing here does I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import NDArray

from msic.errors import InputError
from msic.grid.stages import StageSet
from msic_codegen.encoding.count_rounding import (
    least_residual_rounding,
    round_to_sum,
    stage_responses,
)
from msic_codegen.encoding.counts import (
    INT32_MAX,
    MIN_ALPHA_BITS,
    RESOLUTION_LIMIT,
    count_resolution,
)

__all__ = ["ERR_POINT", "ERR_RANGE", "FF_ACC_LIMIT", "FF_VEL_LIMIT", "HASH_MUL", "HASH_SEED",
           "PLAN_OK", "Q_LIMIT", "SHAPE_BITS", "VLIM_SHIFT", "CountsPlan", "PlanPlayback",
           "StageTables", "encode_stages", "join_stages", "plan_counts", "planner_summary",
           "play_counts", "setpoint_hash"]

VLIM_SHIFT = 16
"""Velocity limits are stored in 2^-16 count/tick."""
Q_LIMIT = 2**60
"""The largest move unit Q = N B: the remainder (< 5 Q) and 2 Q stay inside int64."""
SHAPE_BITS = 52
"""Largest |b| stored, bits: past a double's precision the float shape has nothing to add."""
PLAN_OK, ERR_RANGE, ERR_POINT = 0, 1, 2
"""The C planner's return codes: planned, |D| outside DIST_MIN..DIST_MAX, no such operating
point (nothing moves after either error)."""
FF_ACC_LIMIT, FF_VEL_LIMIT = 2**30, 2**46
"""The largest a_max (count/tick^2) and v_max (count/tick) a planner takes: the setpoint's
``acc_q32`` (a 2^32) and ``vel_q16`` (v 2^16) stay inside int64."""
HASH_SEED, HASH_MUL = 2166136261, 16777619
"""The harness's setpoint hash: h = h * HASH_MUL + word (mod 2^32), ten words per tick."""


@dataclass(frozen=True)
class StageTables:
    """The planner's data as the header stores it (``shapes`` row-major, stages x m)."""

    m: int
    ns: tuple[int, ...]
    shapes: tuple[int, ...]
    vlim: tuple[int, ...]
    dist_min: int
    dist_max: int
    first: tuple[int, ...] = ()
    """With a schedule: point p's stages are ``first[p]..first[p + 1] - 1`` (empty: one point)."""

    @property
    def points(self) -> int:
        """Operating points (1 without a schedule)."""
        return max(len(self.first) - 1, 1)

    def stage_range(self, point: int) -> range:
        """The stages of operating point ``point``."""
        return range(self.first[point], self.first[point + 1]) if self.first else \
            range(len(self.ns))

    def shape(self, j: int) -> tuple[int, ...]:
        """Stage j's m integer steps."""
        return self.shapes[j * self.m:(j + 1) * self.m]

    def bsum(self, j: int) -> int:
        """B_j = n_j sum_k b_jk, the stage's end velocity in shape units."""
        return self.ns[j] * sum(self.shape(j))


@dataclass(frozen=True)
class CountsPlan:
    """One planned move: stage, ``n`` ticks per step, ``N`` ticks of accelerate + cruise, Q."""

    distance: int
    stage: int
    n: int
    N: int
    q: int
    accel: tuple[int, ...]

    @property
    def ticks(self) -> int:
        """The whole move; setpoints k = 0..ticks."""
        return self.N + len(self.accel) * self.n


@dataclass(frozen=True, eq=False)
class PlanPlayback:
    """Setpoint k = 0..ticks: position (counts), velocity ``vi + vf / Q`` count/tick, accel
    (1/Q count/tick^2), and the feed-forward the C writes: ``floor(v 2^16)`` and
    ``floor(a 2^32)`` (``vel_q16``, ``acc_q32``)."""

    pos: NDArray[Any]
    vi: NDArray[Any]
    vf: NDArray[Any]
    acc: NDArray[Any]
    q: int = 1

    @property
    def vel_q16(self) -> NDArray[Any]:
        """Velocity in 2^-16 count/tick, floored (exact integers)."""
        return ((self.vi.astype(object) * self.q + self.vf.astype(object)) * 2**16) // self.q

    @property
    def acc_q32(self) -> NDArray[Any]:
        """Acceleration in 2^-32 count/tick^2, floored (exact integers)."""
        return (self.acc.astype(object) * 2**32) // self.q


def _stage_limit(b: list[int], n: int, v_max_t: Fraction, a_max_t: Fraction) -> Fraction:
    """The exact end-velocity limit of shape ``b`` (count/tick) under both limits."""
    B = n * sum(b)
    peak_v = n * max(abs(x) for x in np.cumsum(b).tolist())
    return min(v_max_t * B / max(peak_v, B), a_max_t * B / max(abs(x) for x in b))


def encode_stages(st: StageSet, counts_per_m: float, a_max: float, v_max: float) -> StageTables:
    """The stages as int64 shapes whose plans fit int64 over the whole range.

    Each shape is scaled as far as ``2^SHAPE_BITS``, ``|b D| < 2^62`` and
    ``Q = N B <= Q_LIMIT`` (at the range's longest move) allow, and rounded
    floor-or-ceil per step to leave the least residual at the stage's end
    (:func:`least_residual_rounding`).

    Parameters
    ----------
    st : StageSet
        The stages (:func:`msic.grid.stages.choose_stages`).
    counts_per_m : float
        C, counts per metre.
    a_max, v_max : float
        m/s^2, m/s.

    Returns
    -------
    StageTables

    Raises
    ------
    InputError
        ``distance_range`` out of int32 counts, finer than the count resolution
        allows at its short end, or so long that a stage keeps fewer than
        ``MIN_ALPHA_BITS`` bits.
    """
    rate, m, c = st.rate, st.m, counts_per_m
    d_min, d_max = round(st.d_min * c), round(st.d_max * c)
    rng = f"{st.d_min:g},{st.d_max:g}"
    if d_min < 1 or d_max > INT32_MAX:
        raise InputError("distance_range", rng, f"distances of 1..{INT32_MAX} counts (int32) "
                         f"({1 / c:.3g}..{INT32_MAX / c:.6g} m at {c:g} counts/m)")
    v_max_t = Fraction(v_max) * Fraction(c) / rate
    a_max_t = Fraction(a_max) * Fraction(c) / rate**2
    if a_max_t >= FF_ACC_LIMIT or v_max_t >= FF_VEL_LIMIT:
        raise InputError("counts_per_m", c, f"a scale at which a_max is under {FF_ACC_LIMIT:g} "
                         f"count/tick^2 and v_max under {FF_VEL_LIMIT:g} count/tick (the "
                         "feed-forward's Q32 and Q16 in 64 bits)",
                         f"{float(a_max_t):.4g} count/tick^2, {float(v_max_t):.4g} count/tick")
    w = st.modes.freqs
    limit = min(2**SHAPE_BITS, 2**62 // d_max)
    ns, shapes, vlims = [], [], []
    for j, n in enumerate(st.ns):
        s = st.shapes[j]
        v_t = float(st.v_lim[j]) * c / rate
        n_est = max(m * n, math.ceil(d_max / v_t)) + 2
        k = min(limit / float(np.max(np.abs(s))), Q_LIMIT / (n_est * n * float(s.sum())))
        for _ in range(20):
            real = s * k
            G = stage_responses(n, m, rate, w, st.modes.zetas) * w[:, None]
            b = least_residual_rounding(real, round_to_sum(real, None, limit), limit, G,
                                        G @ real)
            vlim = math.floor(_stage_limit(b, n, v_max_t, a_max_t) * 2**VLIM_SHIFT)
            N = max(m * n, -(-(d_max << VLIM_SHIFT) // vlim)) if vlim > 0 else 0
            if vlim > 0 and N * n * sum(b) <= Q_LIMIT:
                break
            k *= 0.99
        if max(abs(x) for x in b) < 2**MIN_ALPHA_BITS or vlim < 1:
            raise InputError("distance_range", rng, "a range whose longest move keeps "
                             f"{MIN_ALPHA_BITS} bits in every stored step (64-bit exact "
                             "planning)", f"stage {j} ({n} ticks per step) keeps "
                             f"{math.log2(max(1, max(abs(x) for x in b))):.1f}")
        ns.append(n)
        shapes += b
        vlims.append(vlim)
    tabs = StageTables(m, tuple(ns), tuple(shapes), tuple(vlims), d_min, d_max)
    short = plan_counts(tabs, d_min)
    v_short = d_min / short.N * rate / c                  # m/s, the slowest planned move
    if count_resolution(c, w[:st.modes.n_modes], v_short) > RESOLUTION_LIMIT:
        raise InputError("distance_range", rng, "a shortest move whose half-count rounding "
                         f"stays under {100 * RESOLUTION_LIMIT:g} % of its v/w",
                         f"{st.d_min:g} m moves at {v_short:.3g} m/s; raise MIN or "
                         "--counts-per-m")
    return tabs


def join_stages(parts: list[StageTables]) -> StageTables:
    """One table of every operating point's stages, ``first`` marking where each begins.

    Parameters
    ----------
    parts : list of StageTables
        One per point, the same m and distance range.

    Returns
    -------
    StageTables
    """
    first = [0]
    for p in parts:
        first.append(first[-1] + len(p.ns))
    return StageTables(parts[0].m, sum((p.ns for p in parts), ()),
                       sum((p.shapes for p in parts), ()), sum((p.vlim for p in parts), ()),
                       parts[0].dist_min, parts[0].dist_max, tuple(first))


def plan_counts(t: StageTables, distance: int, point: int = 0, n_min: int = 0) -> CountsPlan:
    """The move the C planner makes for ``distance`` counts (same integers, same tie-break).

    With ``n_min`` (``<p>_plan_min_ticks``) the move takes at least that many ticks: each
    stage's cruise is lengthened to end there, a stage whose unit ``Q = N n B`` would pass
    the player's 2^60 (or whose ticks would pass 32 bits) is passed over.

    Parameters
    ----------
    t : StageTables
        The stored stages.
    distance : int
        D, counts (either sign).
    point : int
        The operating point (a schedule's; 0 without one).
    n_min : int
        Fewest ticks of the move (0: the fewest the limits allow).

    Returns
    -------
    CountsPlan

    Raises
    ------
    InputError
        |D| outside ``dist_min..dist_max``, or ``n_min`` no stage can be stretched to (the
        C planner returns ``ERR_RANGE``).
    """
    d = int(distance)
    if not t.dist_min <= abs(d) <= t.dist_max:
        raise InputError("distance", d, f"|D| within {t.dist_min}..{t.dist_max} counts")
    best: tuple[int, int, int] | None = None
    for j in t.stage_range(point):
        n, vl = t.ns[j], t.vlim[j]
        N = max(t.m * n, -(-(abs(d) << VLIM_SHIFT) // vl))
        if n_min:
            N = max(N, n_min - t.m * n)
            bs = sum(t.shape(j))
            if bs <= 0 or N > (1 << 60) // (n * bs) or t.m * n + N > 2**32 - 1:
                continue
        if best is None or t.m * n + N < best[0]:
            best = (t.m * n + N, j, N)
    if best is None:
        raise InputError("n_min", n_min, "a move length the stages can be stretched to "
                         "(their unit N n B within 2^60, ticks within 32 bits)")
    _, j, N = best
    return CountsPlan(d, j, t.ns[j], N, N * t.bsum(j), tuple(b * d for b in t.shape(j)))


def tick_accel(p: CountsPlan) -> NDArray[Any]:
    """Acceleration over each tick, 1/Q count/tick^2 (int64: |b D| < 2^61)."""
    a = np.asarray(p.accel, dtype=np.int64)
    cruise = p.N - len(p.accel) * p.n
    return np.concatenate((np.repeat(a, p.n), np.zeros(cruise, np.int64), np.repeat(-a, p.n)))


def play_counts(p: CountsPlan) -> PlanPlayback:
    """Every setpoint of the planned move, exact (Python integers where int64 would overflow).

    Parameters
    ----------
    p : CountsPlan
        The plan.

    Returns
    -------
    PlanPlayback
        Arrays of length ``ticks + 1``.
    """
    a = np.concatenate((tick_accel(p), np.zeros(1, np.int64)))
    ao = a.astype(object)
    v = np.concatenate(([0], np.cumsum(ao[:-1]))).astype(object)
    x2 = np.concatenate(([0], np.cumsum(2 * v[:-1] + ao[:-1]))).astype(object)
    q = p.q
    return PlanPlayback((x2 + q) // (2 * q), v // q, v % q, a, q)


def setpoint_hash(pb: PlanPlayback) -> int:
    """The harness's hash of every setpoint: words pos, vi, vf lo/hi, acc lo/hi, vel_q16 lo/hi,
    acc_q32 lo/hi per tick.

    Parameters
    ----------
    pb : PlanPlayback
        The setpoints.

    Returns
    -------
    int
        ``h = h * HASH_MUL + w (mod 2^32)`` over the words from ``HASH_SEED``.
    """
    mask = 0xFFFFFFFF
    vf = pb.vf.astype(object)
    acc = pb.acc.astype(np.int64).view(np.uint64)
    v16 = pb.vel_q16 & (2**64 - 1)
    a32 = pb.acc_q32 & (2**64 - 1)
    words = np.stack([pb.pos.astype(object) & mask, pb.vi.astype(object) & mask, vf & mask,
                      vf >> 32, acc & np.uint64(mask), acc >> np.uint64(32), v16 & mask,
                      v16 >> 32, a32 & mask, a32 >> 32],
                     axis=1).astype(np.uint64).ravel()
    L = words.size
    pw = np.cumprod(np.full(L, HASH_MUL, dtype=np.uint64))          # P^1..P^L mod 2^64
    tail = np.concatenate((pw[::-1][1:], np.ones(1, np.uint64)))      # P^(L-1-i)
    with np.errstate(over="ignore"):                                  # wrapping is the point
        total = np.uint64(HASH_SEED) * pw[-1] + np.sum(words * tail, dtype=np.uint64)
    return int(total) & mask


def planner_summary(st: StageSet, tabs: StageTables) -> dict[str, Any]:
    """The ``planner`` key of the summary: the range, the stages and what they cost.

    Parameters
    ----------
    st : StageSet
        The stages chosen (:func:`msic.grid.stages.choose_stages`).
    tabs : StageTables
        As the header stores them.

    Returns
    -------
    dict
        ``distance_range`` (m), ``dist_min_counts``/``dist_max_counts``, ``stages``,
        ``stage_ticks`` (per step), ``stage_loss_ticks``/``stage_loss`` (the most a
        distance takes over the best stage length) and ``plan_divisions`` (64-bit
        divisions per plan on the drive).
    """
    return {"distance_range": [st.d_min, st.d_max], "dist_min_counts": tabs.dist_min,
            "dist_max_counts": tabs.dist_max, "stages": len(tabs.ns),
            "stage_ticks": list(tabs.ns), "stage_loss_ticks": st.loss_ticks,
            "stage_loss": st.loss,
            "plan_divisions": max(len(tabs.stage_range(p)) for p in range(tabs.points)) + tabs.m}
