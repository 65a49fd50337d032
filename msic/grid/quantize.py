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

Cost of the exact grid: ``m n - tau_a rate < m`` ticks from the steps (``n``
rounds up), plus ``ceil(D) - D < 1`` from the cruise (``D = d rate / v_max``),
so the move takes at most ``ceil(T rate) + m`` ticks (T: the continuous move).
A move too short to reach v_max has no cruise to absorb anything and its
continuous optimum sits on a corner of max|A_k|(tau_a), where T can depend
steeply on tau_a (small a_max); there the grid usually costs < 2 m ticks, but
not always (see ``cost_bound_ticks``; the validator warns).

The grid itself (rate, phases in ticks, :class:`~msic.grid.tick_timing.QuantizedDesign`)
is :mod:`msic.grid.tick_timing`; the same command as integers for a drive in
counts is :mod:`msic_codegen.encoding.counts`.  Pure functions; nothing here does I/O.
"""

from __future__ import annotations

import math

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
from msic.errors import DesignError, InfeasibleError, check_positive
from msic.grid.tick_timing import (
    MAX_PLAYBACK_TICKS,
    MAX_TICKS,
    REL_TOL,
    QuantizedDesign,
    check_nyquist,
    check_rate,
)
from msic.types import FloatArray

__all__ = ["CHUNK", "SHORT_GRID", "quantize_exact", "quantize_optimal", "quantize_round",
           "smallest_step_ticks"]

SHORT_GRID = 4096
"""Short moves: step lengths tried on a grid of this many, then every one near the best."""
CHUNK = 256
"""Step lengths whose peaks are computed in one vectorized batch."""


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

    Parameters
    ----------
    dm : DesignModes
        The modes (Eq. 6 rows).
    rate : int
        Hz.
    a_max : float
        m/s^2.
    v : float
        The stage's end velocity v_f, m/s.
    n_max : int, optional
        Largest ticks per step to try [as far as a stage of MAX_SPAN_PERIODS periods].

    Returns
    -------
    (int, StepCommand)
        Ticks per step n and the stage solved at ``tau_a = m n / rate``.

    Raises
    ------
    InfeasibleError
        No n up to ``n_max`` keeps |A_k| <= a_max.
    """
    m = dm.m
    n_lo = max(1, math.ceil(v / a_max * rate / m * (1 - REL_TOL)))
    if n_max is None:
        period_max = 2 * np.pi / float(dm.freqs.min())
        tau_stop = v / a_max + MAX_SPAN_PERIODS * max(period_max, v / a_max)
        n_max = math.ceil(tau_stop * rate / m)
    for start in range(n_lo, n_max + 1, CHUNK):
        ns = np.arange(start, min(start + CHUNK, n_max + 1), dtype=np.int64)
        g = _peaks_and_overshoot(dm, ns, rate, v)[0]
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
    check_nyquist(r, dm.freqs)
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

    Parameters
    ----------
    dm : DesignModes
        The modes (Eq. 6 rows).
    rate : object
        Hz (checked by :func:`~msic.grid.tick_timing.check_rate`).
    a_max, v_max, distance : float
        m/s^2, m/s, m.
    reference : Move, optional
        The continuous move.

    Returns
    -------
    QuantizedDesign
        ``quantize='exact'``.

    Raises
    ------
    InputError
        A rate, limit or distance out of range.
    DesignError
        Above Nyquist, no step length within a_max, or a move over MAX_PLAYBACK_TICKS.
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

    Parameters
    ----------
    move : Move
        The continuous move (:func:`msic.core.move.plan_move`).
    rate : object
        Hz.
    a_max : float, optional
        The limit to record [the stage's peak |A_k|].

    Returns
    -------
    QuantizedDesign
        ``quantize='round'``.

    Raises
    ------
    MsicError
        A rate out of range (InputError) or above Nyquist (DesignError).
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
                     time_limit: float = 60.0, j_max: float | None = None,
                     spill: object = None) -> QuantizedDesign:
    """The optimal digital command's move (module docstring) as a drive-table design.

    ``dm``: the modes, plain or with derivative rows on every mode (ZVD); EI's
    virtual frequencies have no LP counterpart here.  Each run of equal per-tick
    accelerations of the stage is one step; the last single tick of the run
    whose acceleration is smallest is split off as a one-tick step when there is
    none, so that the integer encoding can end on the target count
    (:func:`msic_codegen.encoding.counts.encode_counts`).  ``reference``: the continuous MSIC to
    report against.  ``j_max``: a jerk limit, m/s^3 (from rest, through the cruise and back to rest:
    the LP's rows hold at the stage's two ends, where the table joins it to the cruise).

    Parameters
    ----------
    dm : DesignModes
        The modes.
    rate : object
        Hz.
    a_max, v_max, distance : float
        m/s^2, m/s, m.
    reference : Move, optional
        The continuous MSIC.
    time_limit : float
        Seconds the LP bisection may take.
    j_max : float, optional
        m/s^3 [none].
    spill : SpillBound, optional
        Bounds on eta and theta at every tick (:mod:`msic.grid.optimal_spill`) [none].

    Returns
    -------
    QuantizedDesign
        ``quantize='optimal'``.

    Raises
    ------
    InputError
        A rate, limit or distance out of range.
    DesignError
        EI, ZVD rows on some modes only, above Nyquist, or no command found.
    """
    rate, a_max, v_max, distance = _check_inputs(dm, rate, a_max, v_max, distance)
    if dm.freqs.size > dm.n_modes:
        raise DesignError("robust", "ei", "zv or zvd with quantize=optimal (for robustness "
                          "over a band, msic compare --optimal-zvd)")
    zvd = bool(dm.zvd.any())
    if zvd and not bool(dm.zvd.all()):
        raise DesignError("zvd_modes", [int(i) + 1 for i in np.flatnonzero(dm.zvd)],
                          "every mode (derivative rows on all) with quantize=optimal")
    from msic.core.move import plan_move
    from msic.grid.optimal import OptimalOptions, optimal_move

    ref = reference if reference is not None else plan_move(dm, a_max, v_max, distance)
    w, z = dm.freqs[:dm.n_modes], dm.zetas[:dm.n_modes]
    mv = optimal_move(w, a_max, v_max, distance, rate, z,
                      OptimalOptions(zvd=zvd, time_limit=time_limit, j_max=j_max,
                                     spill=spill))  # type: ignore[arg-type]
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
