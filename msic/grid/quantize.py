"""Tick-exact MSIC design: every step boundary on the drive's sample grid.

A drive plays setpoints every ``1 / rate`` seconds.  The MSIC's equidistant
steps (Eq. 2, ``tau_k = (k - 1) dtau``) land on that grid exactly when
``dtau = n / rate`` for a whole number of ticks ``n``.  Eq. 6-7 solve for the
amplitudes at *any* ``tau_a = m dtau``, so solving again at ``tau_a = m n /
rate`` gives a command that is zero-vibration on the grid itself, to the
precision of the solve, not to the size of a tick.

- :func:`quantize_exact`: the smallest ``n`` whose solved steps keep
  ``|A_k| <= a_max`` (section 2.2's criterion, over whole ticks), then a cruise
  of whole ticks with the cruise velocity lowered (never raised) so the move
  still covers ``d`` exactly; where that stage's velocity would overshoot
  ``v_max`` (ZVD stages do) or the move is too short to cruise, the step length
  with the fewest ticks in all, with |A_k| <= a_max and |velocity| <= v_max.
  The deceleration stage is the acceleration stage negated (:mod:`msic.core.move`),
  so ``d = v (tau_a + tau_c)`` and with ``N = (tau_a + tau_c) rate`` whole,
  ``v = d rate / N``.
- :func:`quantize_round`: the continuous design's step times rounded to the
  nearest tick, amplitudes unchanged: what other firmware does, for comparison.
- :func:`quantize_optimal`: not an MSIC but the optimal digital command
  (:mod:`msic.grid.optimal`: the fewest ticks of any command on this grid that leaves
  the modes at rest, from linear programs) in the same form: its runs of equal
  per-tick accelerations are the steps, then a whole-tick cruise and the stage
  negated, so a drive plays it with the same table and player.
- :func:`encode_counts`: the same command as integers for a drive in counts:
  acceleration per tick in units of 1/Q count/tick^2, so playback is integer
  adds that end on the target count with zero velocity.

Cost of the exact grid: ``m n - tau_a rate < m`` ticks from the steps (``n``
rounds up), plus ``ceil(D) - D < 1`` from the cruise (``D = d rate / v_max``),
so the move takes at most ``ceil(T rate) + m`` ticks (T: the continuous move).
A move too short to reach v_max has no cruise to absorb anything and its
continuous optimum sits on a corner of max|A_k|(tau_a), where T can depend
steeply on tau_a (small a_max); there the grid usually costs < 2 m ticks, but
not always (see ``cost_bound_ticks``; the validator warns).

Pure functions and frozen dataclasses; nothing here does I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from msic.core.design import (
    DesignModes,
    IllConditionedError,
    StepCommand,
    amplitudes_batch,
    design_steps,
)
from msic.core.fastest import MAX_SPAN_PERIODS
from msic.core.move import Move
from msic.core.profile import Profile
from msic.errors import DesignError, InfeasibleError, check_positive

FloatArray = NDArray[np.float64]

MAX_RATE = 1_000_000
"""Above 1 MHz no drive plays setpoints; the tick counts would also outgrow int32."""
MAX_TICKS = 2**31 - 1
MAX_PLAYBACK_TICKS = 10_000_000
"""Moves longer than this many ticks are refused: their playback would not fit in memory."""
SHORT_GRID = 4096
"""Short moves: step lengths tried on a grid of this many, then every one near the best."""
MIN_SAMPLES_PER_PERIOD = 10.0
"""Below this many samples per period a frequency is warned about."""
CHUNK = 256
REL_TOL = 1e-12
"""Slack when comparing tick counts computed in floating point with whole numbers."""

ALPHA_LIMIT = 2**31 - 1 - 64
"""Largest |acceleration| in table units, so it and its negation fit int32."""
POS_LIMIT = 2**61
"""Largest |position| in 1/(2Q) counts, leaving int64 headroom for overshoot and 2v + a."""
RESOLUTION_LIMIT = 0.01
"""Half a count may be at most this fraction of the smallest unshaped residual v / w."""
MIN_ALPHA_BITS = 20
"""The binding step must use at least this many bits of its int32 (else the steps round)."""
ENDS_EXACTLY = ("exact", "optimal")
"""Quantizations whose move ends exactly at the distance, at rest (not 'round')."""


def check_rate(rate: object) -> int:
    """The drive's sample rate as an int, or a DesignError: a positive whole number of Hz."""
    allowed = f"a positive whole number of Hz (the drive's sample rate), at most {MAX_RATE}"
    if isinstance(rate, bool):
        raise DesignError("rate", rate, allowed)
    if isinstance(rate, str):
        try:
            value = float(rate.strip())
        except ValueError:
            raise DesignError("rate", rate, allowed) from None
    else:
        try:
            value = float(rate)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise DesignError("rate", rate, allowed) from None
    if not (math.isfinite(value) and value == int(value) and 1 <= value <= MAX_RATE):
        raise DesignError("rate", rate, allowed)
    return int(value)


def samples_per_period(rate: int, omegas: FloatArray) -> FloatArray:
    """Ticks per oscillation period, ``2 pi rate / w``."""
    return 2 * np.pi * rate / np.asarray(omegas, dtype=float)


def check_nyquist(rate: int, omegas: FloatArray, name: str = "rate") -> None:
    """Refuse a rate at or below twice a frequency (it would be above Nyquist)."""
    w = np.asarray(omegas, dtype=float)
    spp = samples_per_period(rate, w)
    bad = np.flatnonzero(spp <= 2.0)
    if bad.size:
        wb = float(w[bad].max())
        need = math.floor(wb / np.pi) + 1
        raise DesignError(name, rate, f"a sample rate above twice every frequency: at least "
                          f"{need} Hz", f"{wb:.6g} rad/s = {wb / (2 * np.pi):.6g} Hz is above "
                          f"the Nyquist frequency {rate / 2:g} Hz")


def sparse_frequencies(rate: int, omegas: FloatArray) -> list[tuple[float, float]]:
    """(w, samples per period) of each frequency sampled fewer than 10 times a period."""
    w = np.asarray(omegas, dtype=float)
    spp = samples_per_period(rate, w)
    return [(float(a), float(b)) for a, b in zip(w, spp, strict=True)
            if b < MIN_SAMPLES_PER_PERIOD]


class TickTiming:
    """Phase lengths in ticks, from ``rate``, ``step_lengths`` and ``ticks_cruise``."""

    rate: int
    step_lengths: tuple[int, ...]
    ticks_cruise: int

    @property
    def m(self) -> int:
        return len(self.step_lengths)

    @property
    def step_ticks(self) -> int:
        """Ticks per step when all steps are equal (always for 'exact'), else 0."""
        return self.step_lengths[0] if len(set(self.step_lengths)) == 1 else 0

    @property
    def ticks_accel(self) -> int:
        return int(sum(self.step_lengths))

    @property
    def ticks_total(self) -> int:
        return 2 * self.ticks_accel + self.ticks_cruise

    @property
    def tau_a(self) -> float:
        return self.ticks_accel / self.rate

    @property
    def T(self) -> float:
        return self.ticks_total / self.rate


@dataclass(frozen=True)
class QuantizedDesign(TickTiming):
    """A rest-to-rest move on a tick grid: accelerate, cruise, decelerate (negated steps).

    ``amplitudes``: A_k in m/s^2, step k held ``step_lengths[k]`` ticks; the
    cruise is ``ticks_cruise`` ticks at ``v_cruise``; then the steps negated.
    ``tau_a_continuous``/``T_continuous``: the continuous design it is measured
    against (:func:`msic.core.move.plan_move`, same limits).
    """

    rate: int
    modes: DesignModes
    amplitudes: FloatArray
    step_lengths: tuple[int, ...]
    ticks_cruise: int
    v_cruise: float
    a_max: float
    v_max: float
    distance: float
    quantize: str
    limited_by: str
    tau_a_continuous: float
    T_continuous: float
    j_max: float = 0.0
    """The jerk limit the command was designed with, m/s^3 (0: none)."""

    @property
    def ends_exactly(self) -> bool:
        return self.quantize in ENDS_EXACTLY

    @property
    def cost_ticks(self) -> float:
        """Move time over the continuous design's, in ticks (what the grid cost)."""
        return self.ticks_total - self.T_continuous * self.rate

    @property
    def cost_bound_ticks(self) -> int:
        """The ticks the exact grid should take at most: ``ceil(T rate) + m`` (2 m when short).

        A v_max-limited move rounds its steps up (< m ticks, whenever the feasible
        window the continuous tau_a opens is at least m ticks wide, as it is but
        for pathological designs) and its cruise up (< 1).  A distance-limited
        one rounds both stages (< 2 m) when T(tau_a) is flat near its optimum;
        with a small a_max it is not (a_max = 1e-3 m/s^2: ~100 ticks over).
        """
        extra = self.m if self.limited_by == "v_max" else 2 * self.m
        return math.ceil(self.T_continuous * self.rate * (1 - REL_TOL)) + extra

    @cached_property
    def profile(self) -> Profile:
        """The move as a piecewise-constant acceleration, breakpoints on whole ticks."""
        L = np.asarray(self.step_lengths)
        edges_up = np.concatenate(([0], np.cumsum(L)))
        start_down = self.ticks_accel + self.ticks_cruise
        ticks = np.concatenate((edges_up, start_down + edges_up))
        acc = np.concatenate((self.amplitudes, [0.0], -self.amplitudes))
        return Profile(ticks / self.rate, acc)


def _peaks(dm: DesignModes, ns: NDArray[np.int64], rate: int, v: float) -> FloatArray:
    """max_k |A_k| at tau_a = m n / rate for many n (inf where singular)."""
    return _peaks_and_overshoot(dm, ns, rate, v)[0]


def _peaks_and_overshoot(dm: DesignModes, ns: NDArray[np.int64], rate: int,
                         v: float) -> tuple[FloatArray, FloatArray]:
    """max_k |A_k| and max |velocity| / v over the stage, for many n (inf where singular)."""
    amps = amplitudes_batch(dm, (dm.m * ns) / rate, v)
    g = np.max(np.abs(amps), axis=-1)
    r = np.max(np.abs(np.cumsum(amps, axis=-1)), axis=-1) * (ns / rate) / v
    ok = np.isfinite(g)
    return np.where(ok, g, np.inf), np.where(ok, np.maximum(r, 1.0), np.inf)


def _overshoot(stage: StepCommand) -> float:
    """The stage's peak |velocity| over its end velocity (>= 1; ZVD stages overshoot)."""
    return max(float(np.max(np.abs(stage.profile.v_edges))) / stage.v_f, 1.0)


def _solve(dm: DesignModes, n: int, rate: int, v: float, a_max: float) -> StepCommand | None:
    """The checked design at n ticks per step, or None if ill-conditioned or over a_max."""
    try:
        stage = design_steps(dm, (dm.m * n) / rate, v)
    except IllConditionedError:
        return None
    return stage if stage.a_peak <= a_max else None


def smallest_step_ticks(dm: DesignModes, rate: int, a_max: float, v: float,
                        n_max: int | None = None) -> tuple[int, StepCommand]:
    """The smallest whole number of ticks per step whose Eq. 6 solve keeps |A_k| <= a_max.

    Scans every integer n upward from the rigid-body bound ``v / (a_max m)`` s
    (no command reaches v sooner), in vectorized chunks; a candidate is kept
    only if :func:`msic.core.design.design_steps` accepts it (well-conditioned,
    residual <= 1e-9) and its peak is within ``a_max``.
    """
    m = dm.m
    n_lo = max(1, math.ceil(v / a_max * rate / m * (1 - REL_TOL)))
    if n_max is None:
        period_max = 2 * np.pi / float(dm.omegas.min())
        tau_stop = v / a_max + MAX_SPAN_PERIODS * max(period_max, v / a_max)
        n_max = math.ceil(tau_stop * rate / m)
    for start in range(n_lo, n_max + 1, CHUNK):
        ns = np.arange(start, min(start + CHUNK, n_max + 1), dtype=np.int64)
        g = _peaks(dm, ns, rate, v)
        for i in np.flatnonzero(g <= a_max * (1 + 1e-9)):
            stage = _solve(dm, int(ns[i]), rate, v, a_max)
            if stage is not None:
                return int(ns[i]), stage
    raise InfeasibleError("a_max", a_max, f"an acceleration limit some MSIC of at most "
                          f"{n_max} ticks per step at {rate} Hz can keep while reaching "
                          f"{v:g} m/s")


def _check_inputs(dm: DesignModes, rate: object, a_max: float, v_max: float,
                  distance: float) -> tuple[int, float, float, float]:
    r = check_rate(rate)
    check_nyquist(r, dm.omegas)
    return (r, check_positive("a_max", a_max, "m/s^2"), check_positive("v_max", v_max, "m/s"),
            check_positive("distance", distance, "m"))


def quantize_exact(dm: DesignModes, rate: object, a_max: float = 1.0, v_max: float = 0.4,
                   distance: float = 1.5, reference: Move | None = None) -> QuantizedDesign:
    """The tick-exact MSIC move (module docstring): whole-tick steps and cruise, ends at d.

    Of all whole step lengths, the one whose move takes the fewest ticks, with
    |A_k| <= a_max and |velocity| <= v_max throughout (a ZVD stage's velocity
    overshoots its end value, so its cruise is lowered until the peak is v_max).
    ``reference``: the continuous move to report the cost against (computed if
    not given, with :func:`msic.core.move.plan_move`).
    """
    rate, a_max, v_max, distance = _check_inputs(dm, rate, a_max, v_max, distance)
    # no command beats the rigid-body bang-coast-bang move (TORB): refuse early what cannot fit
    t_rigid = (distance / v_max + v_max / a_max if distance >= v_max**2 / a_max
               else 2 * math.sqrt(distance / a_max))
    if t_rigid * rate > MAX_PLAYBACK_TICKS:
        raise DesignError("rate", rate, f"a rate, distance and a_max for which the move fits "
                          f"{MAX_PLAYBACK_TICKS} ticks", f"even a rigid-body move takes "
                          f"{t_rigid * rate:.4g} ticks")
    if reference is None:
        from msic.core.move import plan_move

        reference = plan_move(dm, a_max, v_max, distance)
    ref = reference
    m = dm.m
    # D: ticks of accelerate + cruise at v_max; the move needs a whole number N >= D of them
    D = distance * rate / v_max
    n_move = math.ceil(D * (1 - REL_TOL))
    v0 = min(v_max, distance * rate / n_move)
    n_cap = MAX_PLAYBACK_TICKS // (2 * m)
    # the smallest step length at the full cruise velocity bounds the search below
    n_up = n_cap
    try:
        n, stage = smallest_step_ticks(dm, rate, a_max, v0, n_max=n_cap)
        if m * n <= n_move and stage.v_f * _overshoot(stage) <= v_max * (1 + 1e-12):
            return QuantizedDesign(rate, dm, stage.amplitudes, (n,) * m, n_move - m * n,
                                   stage.v_f, a_max, v_max, distance, "exact", "v_max",
                                   ref.tau_a, ref.T)
        n_up = min(n_cap, n)
    except InfeasibleError:
        if m * n_cap <= n_move:
            raise DesignError("rate", rate, f"a rate, distance and a_max for which the move "
                              f"fits {MAX_PLAYBACK_TICKS} ticks") from None
    # overshoot or too short to cruise at v_max: every step length up to the bound, fewest ticks
    n_far = max(n_up, math.ceil(_peak_free_ticks(dm, rate, v_max, distance, n_up, n_cap)))
    n, n_move, stage = _fewest_ticks(dm, rate, a_max, v_max, distance, min(n_far, n_cap))
    limited_by = ("v_max" if stage.v_f >= v_max * (1 - 1e-12) else
                  "v_peak" if stage.v_f * _overshoot(stage) >= v_max * (1 - 1e-9) else
                  "distance")
    if n_move + m * n > MAX_PLAYBACK_TICKS:
        raise DesignError("rate", rate, f"a rate, distance and a_max for which the move fits "
                          f"{MAX_PLAYBACK_TICKS} ticks", f"this one takes {n_move + m * n}")
    return QuantizedDesign(rate, dm, stage.amplitudes, (n,) * m, n_move - m * n, stage.v_f,
                           a_max, v_max, distance, "exact", limited_by, ref.tau_a, ref.T)


def _peak_free_ticks(dm: DesignModes, rate: int, v_max: float, distance: float, n: int,
                     n_cap: int) -> float:
    """A step length worth searching up to: past it, even an overshoot-free stage at v_max
    takes more ticks than the smallest step length slowed to keep its peak (T >= tau + d/v)."""
    g, r = _peaks_and_overshoot(dm, np.array([n], dtype=np.int64), rate, 1.0)
    if not np.isfinite(r[0]):
        return n
    total = dm.m * n + distance * rate * float(r[0]) / v_max
    return min(n_cap, (total - distance * rate / v_max) / dm.m + 1)


def _fewest_ticks(dm: DesignModes, rate: int, a_max: float, v_max: float, distance: float,
                  n_fast: int) -> tuple[int, int, StepCommand]:
    """Minimize the ticks ``m n + N`` over step lengths n <= n_fast.

    For each n the fastest allowed velocity is ``min(v_max, v_max / r(n), a_max / g(n))``
    (Eq. 6 is linear in v_f; g = peak |A_k|, r = peak |velocity| per unit end
    velocity), so ``N = max(m n, ceil(d rate / v))``.
    """
    m = dm.m

    def ticks(ns: NDArray[np.int64]) -> tuple[FloatArray, FloatArray]:
        g, r = _peaks_and_overshoot(dm, ns, rate, 1.0)
        with np.errstate(divide="ignore", over="ignore"):
            v_ok = np.minimum(np.minimum(v_max, v_max / r), np.where(g > 0, a_max / g, 0.0))
            need = np.where(v_ok > 0, distance * rate / v_ok, np.inf)
        nm = np.maximum(m * ns, np.ceil(np.minimum(need, 4.0 * MAX_TICKS) * (1 - REL_TOL)))
        return nm, m * ns + nm

    if n_fast <= SHORT_GRID:
        ns = np.arange(1, n_fast + 1, dtype=np.int64)
    else:
        # a coarse grid, then every step length near its best few (memory stays bounded)
        coarse = np.unique(np.linspace(1, n_fast, SHORT_GRID).astype(np.int64))
        _, tot = ticks(coarse)
        gap = int(np.ceil(n_fast / SHORT_GRID))
        near = [np.arange(max(1, c - gap), min(n_fast, c + gap) + 1)
                for c in coarse[np.argsort(tot, kind="stable")[:8]]]
        ns = np.unique(np.concatenate([coarse, *near])).astype(np.int64)
    n_move, total = ticks(ns)
    for i in np.argsort(total, kind="stable"):
        if not np.isfinite(total[i]) or total[i] > MAX_TICKS:
            break
        nm = int(n_move[i])
        stage = _solve(dm, int(ns[i]), rate, distance * rate / nm, a_max)
        if stage is not None:
            return int(ns[i]), nm, stage
    raise InfeasibleError("distance", distance, f"a distance an MSIC on a {rate} Hz grid "
                          f"can cover within a_max={a_max:g} m/s^2")


def quantize_round(move: Move, rate: object, a_max: float | None = None) -> QuantizedDesign:
    """The continuous ``move`` with every step time rounded to the nearest tick (comparison).

    Amplitudes are kept, so the steps have unequal lengths, the velocity reached
    is ``sum A_k L_k / rate`` (not v_f) and the move ends near, not at, d.
    """
    dm = move.stage.modes
    r, a_lim, v_max, distance = _check_inputs(
        dm, rate, move.stage.a_peak if a_max is None else a_max, move.v_max, move.distance)
    m = move.stage.m
    edges = np.rint(np.arange(m + 1) * move.stage.dtau * r).astype(np.int64)
    lengths = tuple(int(x) for x in np.diff(edges))
    n_move = int(np.rint((move.tau_a + move.tau_c) * r))
    cruise = max(n_move - int(edges[-1]), 0)
    amps = move.stage.amplitudes.copy()
    v = float(np.dot(amps, lengths)) / r
    return QuantizedDesign(r, dm, amps, lengths, cruise, v, a_lim, v_max, distance, "round",
                           move.limited_by, move.tau_a, move.T)


def quantize_optimal(dm: DesignModes, rate: object, a_max: float = 1.0, v_max: float = 0.4,
                     distance: float = 1.5, reference: Move | None = None,
                     time_limit: float = 60.0, j_max: float | None = None) -> QuantizedDesign:
    """The optimal digital command's move (module docstring) as a drive-table design.

    ``dm``: the modes, plain or with derivative rows on every mode (ZVD); EI's
    virtual frequencies have no LP counterpart here.  Each run of equal per-tick
    accelerations of the stage is one step; the last single tick of the run
    whose acceleration is smallest is split off as a one-tick step when there is
    none, so that the integer encoding can end on the target count
    (:func:`encode_counts`).  ``reference``: the continuous MSIC to report against.
    ``j_max``: a jerk limit, m/s^3 (from rest, through the cruise and back to rest:
    the LP's rows hold at the stage's two ends, where the table joins it to the cruise).
    """
    rate, a_max, v_max, distance = _check_inputs(dm, rate, a_max, v_max, distance)
    if dm.omegas.size > dm.n_modes:
        raise DesignError("robust", "ei", "zv or zvd with quantize=optimal (for robustness "
                          "over a band, msic compare --optimal-zvd)")
    zvd = bool(dm.zvd.any())
    if zvd and not bool(dm.zvd.all()):
        raise DesignError("zvd_modes", [int(i) + 1 for i in np.flatnonzero(dm.zvd)],
                          "every mode (derivative rows on all) with quantize=optimal")
    from msic.core.move import plan_move
    from msic.grid.optimal import OptimalOptions, optimal_move

    ref = reference if reference is not None else plan_move(dm, a_max, v_max, distance)
    w, z = dm.omegas[:dm.n_modes], dm.zetas[:dm.n_modes]
    mv = optimal_move(w, a_max, v_max, distance, rate, z,
                      OptimalOptions(zvd=zvd, time_limit=time_limit, j_max=j_max))
    assert mv.stage is not None
    n = mv.stage.n
    up = mv.a[:n]
    starts = np.flatnonzero(np.concatenate(([True], up[1:] != up[:-1])))
    lengths = np.diff(np.append(starts, n))
    amps = up[starts]
    if not np.any(lengths == 1):
        k = int(np.argmin(np.abs(amps)))
        lengths = np.insert(lengths, k + 1, 1)
        lengths[k] -= 1
        amps = np.insert(amps, k + 1, amps[k])
    n_c = mv.n - 2 * n
    return QuantizedDesign(rate, dm, amps, tuple(int(x) for x in lengths), int(n_c),
                           float(mv.v_cruise), a_max, v_max, distance, "optimal", "v_max",
                           ref.tau_a, ref.T, 0.0 if j_max is None else float(j_max))


# --------------------------------------------------------------------------- drive counts


@dataclass(frozen=True)
class CountsEncoding:
    """The move in drive counts, for pure integer playback.

    Units: acceleration ``accel_q[k]`` in 1/Q count/tick^2; velocity in 1/Q
    count/tick; position in 1/(2Q) count.  Per tick: ``x2 += 2 v + a; v += a``
    (the exact double integral of a held acceleration), the setpoint is
    ``floor((x2 + Q) / (2Q))`` (nearest count).  For 'exact' designs Q is a
    multiple of ``N n / gcd(P, N n)`` (N: ticks of accelerate + cruise) and
    ``n sum(accel_q) = P Q / N``, so the move ends at ``x2 = 2 P Q``: the target
    count P exactly, at velocity 0 (the deceleration is the negated steps).
    """

    counts_per_m: float
    q_scale: int
    accel_q: tuple[int, ...]
    target_counts: int

    def accel_si(self, rate: int) -> FloatArray:
        """The integer steps back in m/s^2."""
        return np.asarray(self.accel_q, dtype=float) * (rate**2 / (self.q_scale
                                                                  * self.counts_per_m))

    def resolution(self) -> float:
        """Relative size of one unit of the binding step (its rounding is below half)."""
        return 1.0 / max(abs(a) for a in self.accel_q)


def target_counts(distance: float, counts_per_m: float) -> int:
    """The distance in whole counts (the move is designed for exactly this many)."""
    c = check_positive("counts_per_m", counts_per_m, "counts/m")
    p = round(distance * c)
    if p < 1:
        raise DesignError("counts_per_m", c, f"at least {1 / distance:.6g} counts/m",
                          f"distance={distance:g} m is less than one count")
    if p > 2**31 - 1:
        raise DesignError("counts_per_m", c, f"at most {(2**31 - 1) / distance:.6g} counts/m",
                          f"the target {p} counts does not fit an int32 position")
    return int(p)


def check_resolution(counts_per_m: float, omegas: FloatArray, v_cruise: float) -> float:
    """Half a count as a fraction of the smallest unshaped residual ``v / w_max``.

    Rounding each setpoint to a count moves the jib by up to half a count; a
    mode sees that as an input error of that size, so it must be small next to
    the oscillation an unshaped move would leave, ``v / w`` (the normalization
    of every residual in the project).  Refuses more than 1 %.
    """
    w = float(np.max(omegas))
    scale = v_cruise / w
    frac = 0.5 / counts_per_m / scale
    if frac > RESOLUTION_LIMIT:
        need = 0.5 / (RESOLUTION_LIMIT * scale)
        raise DesignError(
            "counts_per_m", counts_per_m,
            f"at least {math.ceil(need)} counts/m for this move",
            f"half a count ({1e3 * 0.5 / counts_per_m:.4g} mm) is {100 * frac:.3g} % of the "
            f"smallest unshaped residual v/w = {1e3 * scale:.4g} mm at {w:.6g} rad/s; the "
            f"table would lose resolution {frac / RESOLUTION_LIMIT:.3g} times over the "
            f"{100 * RESOLUTION_LIMIT:g} % allowed")
    return frac


def _round_to_sum(real: FloatArray, total: int | None, limit: int) -> list[int]:
    """Nearest integers within +-limit; if ``total`` is given, adjusted (each by < 1) to sum to it.

    Largest-remainder adjustment: the steps closest to the next integer move first.
    """
    base = [max(-limit, min(limit, int(round(float(x))))) for x in real]
    if total is None:
        return base
    frac = [float(x) - b for x, b in zip(real, base, strict=True)]
    defect = total - sum(base)
    if abs(defect) > 4 * len(base) + 4:
        raise DesignError("counts", defect, "a rounding defect of a few units (internal)")
    while defect:
        s = 1 if defect > 0 else -1
        order = sorted(range(len(base)), key=lambda i: -s * frac[i])
        for i in order:
            if abs(base[i] + s) <= limit:
                base[i] += s
                frac[i] -= s
                defect -= s
                break
        else:
            raise DesignError("a_max", limit, "room for the count rounding (internal)")
    return base


def _round_to_weighted_sum(real: FloatArray, u: NDArray[np.int64], total: int,
                           limit: int) -> list[int]:
    """Nearest integers within +-limit whose sum weighted by ``u`` is ``total``.

    The defect (at most half the weights' sum) is spread evenly over the one-tick
    steps (u = 1), those rounded furthest the other way first: the stage's impulse
    moves by no more than rounding every step by half a unit would (so the residual
    bound of whole-unit rounding holds), and with as many one-tick steps as units of
    defect (jerk-limited tables: every tick is one) no step moves by more than one
    unit beyond its rounding.
    """
    base = np.clip(np.rint(real), -limit, limit).astype(np.int64)
    defect = int(total - int(np.dot(base, u)))
    ones = np.flatnonzero(u == 1)
    if ones.size == 0:
        raise DesignError("step_lengths", [int(x) for x in u], "a one-tick step to absorb "
                          "the count rounding (internal)")
    sign = 1 if defect > 0 else -1
    order = ones[np.argsort(-sign * (real[ones] - base[ones]), kind="stable")]
    share = np.full(order.size, abs(defect) // order.size)
    share[: abs(defect) % order.size] += 1
    base[order] += sign * share
    if np.any(np.abs(base) > limit):
        raise DesignError("a_max", limit, "room in the one-tick steps for the count rounding")
    return [int(x) for x in base]


def encode_counts(qd: QuantizedDesign, counts_per_m: float,
                  target: int | None = None) -> CountsEncoding:
    """The design as int32 step amplitudes in counts (see :class:`CountsEncoding`).

    Q is as large as int32 (the steps) and int64 (the position, 2 Q P) allow, so
    the steps keep ~31 bits; 'exact' designs also get the divisibility above.
    """
    c = check_positive("counts_per_m", counts_per_m, "counts/m")
    p = target_counts(qd.distance, c) if target is None else int(target)
    rate = qd.rate
    a_cnt = qd.amplitudes * (c / rate**2)           # count/tick^2
    peak = float(np.max(np.abs(a_cnt)))
    lim_alpha = ALPHA_LIMIT / peak
    lim_pos = POS_LIMIT / (2.0 * p)
    L = np.asarray(qd.step_lengths, dtype=np.int64)
    if qd.ends_exactly:
        # end at P: N sum_k alpha_k L_k = P Q (N: ticks of accelerate + cruise); with
        # g_L = gcd(L) and u = L / g_L that is sum alpha u = P Q / (N g_L), whole when Q is a
        # multiple of N g_L / gcd(P, N g_L) (equal steps: u = 1, the plain sum)
        g_len = math.gcd(*(int(x) for x in L))
        n_move = qd.ticks_accel + qd.ticks_cruise
        g = math.gcd(p, n_move * g_len)
        base = n_move * g_len // g
        k = int(min(lim_alpha, lim_pos) // base)
        if k < 1:
            raise DesignError("counts_per_m", c, "a scale at which the steps fit int32",
                              f"{base} units per step needed for exact divisibility")
        q = base * k
        total: int | None = (p // g) * k
        u = L // g_len
    else:
        q = int(min(lim_alpha, lim_pos))
        total = None
        u = np.ones_like(L)
    if peak * q < 2**MIN_ALPHA_BITS:
        raise DesignError("distance", qd.distance, "a move whose int32 steps keep at least "
                          f"{MIN_ALPHA_BITS} bits", f"the binding step has {peak * q:.3g} units")
    a_lim = min(int(math.floor(qd.a_max * c / rate**2 * q)), ALPHA_LIMIT)
    real = a_cnt * q
    if total is not None and np.any(u != 1):
        alpha = _round_to_weighted_sum(real, u, total, a_lim)
    else:
        alpha = _round_to_sum(real, total, a_lim)
        if total is not None:
            # each step may round either way (the sum fixed): the way that leaves least residual
            unit = rate**2 / (q * c)                     # m/s^2 per unit of accel_q
            w = qd.modes.omegas[:, None]                # residuals are compared as amp * w
            alpha = _least_residual_rounding(real, alpha, a_lim, _unit_responses(qd) * unit * w,
                                             _design_state(qd) * w[:, 0])
    return CountsEncoding(c, q, tuple(alpha), p)


MAX_COMBINATIONS = 100_000
"""Above this many floor/ceil combinations the rounding search is a local one (pair swaps)."""


def _complex_state(q: FloatArray, qd: FloatArray, w: FloatArray, z: FloatArray) -> NDArray[Any]:
    """(q, q') as one complex number whose modulus is the residual amplitude (msic.core.modal)."""
    return q + 1j * (qd + z * w * q) / (w * np.sqrt(1.0 - z**2))


def _design_state(qd: QuantizedDesign) -> NDArray[Any]:
    from msic.core.modal import modal_state

    dm = qd.modes
    st = modal_state(qd.profile, dm.omegas, dm.zetas)
    return _complex_state(st.q, st.qdot, dm.omegas, dm.zetas)


def _unit_responses(qd: QuantizedDesign) -> NDArray[Any]:
    """(frequencies, m): complex end state per unit m/s^2 added to step k (and taken from
    its negated twin in the deceleration): Eq. 3-4, linear in the step amplitudes."""
    from msic.core.modal import jump_state

    dm = qd.modes
    L = np.asarray(qd.step_lengths)
    start = np.concatenate(([0], np.cumsum(L)[:-1])) / qd.rate
    off = (qd.ticks_accel + qd.ticks_cruise) / qd.rate
    t_end = qd.T
    cols = []
    for k in range(qd.m):
        t0, t1 = start[k], start[k] + L[k] / qd.rate
        times = np.array([t0, t1, t0 + off, t1 + off])
        q, qdot = jump_state(times, np.array([1.0, -1.0, -1.0, 1.0]), dm.omegas, dm.zetas,
                             t_end)
        cols.append(_complex_state(q, qdot, dm.omegas, dm.zetas))
    return np.stack(cols, axis=1)


def _least_residual_rounding(real: FloatArray, start: list[int], limit: int,
                             G: NDArray[Any], base: NDArray[Any]) -> list[int]:
    """Floor-or-ceil per step, same sum as ``start``, minimizing the worst mode's residual.

    The residual of the rounded steps is ``|base + G (alpha - real)|`` per mode
    (G, base already scaled by w), so the search is over which steps round up: all combinations when
    there are few, else pair swaps from ``start`` until none helps.
    """
    lo = np.floor(real).astype(np.int64)
    lo_ok = np.abs(lo) <= limit
    hi_ok = np.abs(lo + 1) <= limit
    ups_needed = int(sum(start) - lo.sum())
    free = np.flatnonzero(lo_ok & hi_ok)
    forced_up = np.flatnonzero(~lo_ok)
    if np.any(~lo_ok & ~hi_ok) or not 0 <= ups_needed - forced_up.size <= free.size:
        return start
    err_lo = lo - real                                   # rounding error if a step rounds down

    def score(ups: NDArray[Any]) -> NDArray[Any]:        # ups: (..., m) of 0/1
        return np.max(np.abs(base + (err_lo + ups) @ G.T), axis=-1)

    k = ups_needed - forced_up.size
    from itertools import combinations

    if math.comb(free.size, k) <= MAX_COMBINATIONS:
        combos = np.array(list(combinations(range(free.size), k)), dtype=np.int64)
        ups = np.zeros((max(len(combos), 1), real.size))
        ups[:, forced_up] = 1
        if k:
            rows = np.repeat(np.arange(len(combos)), k)
            ups[rows, free[combos.ravel()]] = 1
        best = ups[int(np.argmin(score(ups)))]
    else:
        best = (np.asarray(start) - lo).astype(float)
        current = float(score(best))
        improved = True
        while improved:
            improved = False
            for i in np.flatnonzero(best == 1):
                if i in forced_up:
                    continue
                for j in free[best[free] == 0]:
                    trial = best.copy()
                    trial[i], trial[j] = 0, 1
                    sc = float(score(trial))
                    if sc < current:
                        best, current, improved = trial, sc, True
                        break
                if improved:
                    break
    return [int(x) for x in lo + best.astype(np.int64)]
