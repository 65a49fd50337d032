"""Rounding the step amplitudes to integers so that the move still ends where it should.

The int32 encoding (:mod:`msic_codegen.encoding.counts`) scales each step amplitude ``A_k``
(Eq. 2) to a real number of table units and must round it.  With a fixed sum
(the move's end position, ``sum alpha_k u_k = total``) the rounding is chosen
so that the modes' residual stays as small as the rounding allows: the end
state of each mode is linear in the step amplitudes (Eq. 3-4), so its change
per unit of each step is one column of :func:`unit_responses`.

Pure functions; nothing here does I/O.
"""

from __future__ import annotations

import math
from itertools import combinations
from typing import Any

import numpy as np
from numpy.typing import NDArray

from msic.errors import DesignError
from msic.grid.tick_timing import QuantizedDesign
from msic.types import FloatArray, IntArray

__all__ = ["MAX_COMBINATIONS", "MAX_SWAP_ROUNDS", "SWAP_BLOCK", "design_state",
           "least_residual_rounding", "round_to_sum", "round_to_weighted_sum",
           "stage_responses", "unit_responses"]

MAX_COMBINATIONS = 100_000
"""Above this many floor/ceil combinations the rounding search is a local one (pair swaps)."""
MAX_SWAP_ROUNDS = 64
"""Pair-swap rounds of the rounding search beyond MAX_COMBINATIONS (each strictly better)."""
SWAP_BLOCK = 128
"""Steps rounded down per block of the vectorized pair search (memory: modes x block x m)."""


def round_to_sum(real: FloatArray, total: int | None, limit: int) -> list[int]:
    """Nearest integers within +-limit; if ``total`` is given, adjusted (each by < 1) to sum to it.

    Largest-remainder adjustment: the steps closest to the next integer move first.

    Parameters
    ----------
    real : FloatArray
        The amplitudes in table units.
    total : int or None
        The sum to keep (None: plain rounding).
    limit : int
        Largest |integer|.

    Returns
    -------
    list of int
        The rounded amplitudes.

    Raises
    ------
    DesignError
        The sum cannot be met within a few units, or without passing ``limit``.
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


def round_to_weighted_sum(real: FloatArray, u: IntArray, total: int, limit: int) -> list[int]:
    """Nearest integers within +-limit whose sum weighted by ``u`` is ``total``.

    The defect (at most half the weights' sum) is spread evenly over the one-tick
    steps (u = 1), those rounded furthest the other way first: the stage's impulse
    moves by no more than rounding every step by half a unit would (so the residual
    bound of whole-unit rounding holds), and with as many one-tick steps as units of
    defect (jerk-limited tables: every tick is one) no step moves by more than one
    unit beyond its rounding.

    Parameters
    ----------
    real : FloatArray
        The amplitudes in table units.
    u : IntArray
        The weights (step lengths over their gcd).
    total : int
        The weighted sum to keep.
    limit : int
        Largest |integer|.

    Returns
    -------
    list of int
        The rounded amplitudes.

    Raises
    ------
    DesignError
        No one-tick step to absorb the defect, or no room for it within ``limit``.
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


def _complex_state(q: FloatArray, qd: FloatArray, w: FloatArray, z: FloatArray) -> NDArray[Any]:
    """(q, q') as one complex number whose modulus is the residual amplitude (msic.core.modal)."""
    return q + 1j * (qd + z * w * q) / (w * np.sqrt(1.0 - z**2))


def design_state(qd: QuantizedDesign) -> NDArray[Any]:
    """Each mode's end state of the unrounded move, as a complex number.

    Parameters
    ----------
    qd : QuantizedDesign
        The move.

    Returns
    -------
    NDArray
        One complex per design frequency; its modulus is the residual amplitude.
    """
    from msic.core.modal import modal_state

    dm = qd.modes
    st = modal_state(qd.profile, dm.freqs, dm.zetas)
    return _complex_state(st.q, st.qdot, dm.freqs, dm.zetas)


def unit_responses(qd: QuantizedDesign) -> NDArray[Any]:
    """Complex end state per unit m/s^2 added to step k (and taken from its negated twin).

    Parameters
    ----------
    qd : QuantizedDesign
        The move.

    Returns
    -------
    NDArray
        (frequencies, m) complex: Eq. 3-4, linear in the step amplitudes.
    """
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
        q, qdot = jump_state(times, np.array([1.0, -1.0, -1.0, 1.0]), dm.freqs, dm.zetas,
                             t_end)
        cols.append(_complex_state(q, qdot, dm.freqs, dm.zetas))
    return np.stack(cols, axis=1)


def stage_responses(n: int, m: int, rate: int, w: FloatArray, z: FloatArray) -> NDArray[Any]:
    """Complex state at the end of an acceleration stage per unit m/s^2 on each of its steps.

    Parameters
    ----------
    n, m : int
        Ticks per step, steps.
    rate : int
        Hz.
    w, z : FloatArray
        Frequencies (rad/s) and damping ratios.

    Returns
    -------
    NDArray
        (frequencies, m) complex (Eq. 3-4 for one stage: step k over [k n, (k + 1) n) ticks).
    """
    from msic.core.modal import jump_state

    h = n / rate
    cols = []
    for k in range(m):
        q, qdot = jump_state(np.array([k * h, (k + 1) * h]), np.array([1.0, -1.0]), w, z, m * h)
        cols.append(_complex_state(q, qdot, w, z))
    return np.stack(cols, axis=1)


def _best_swaps(state: NDArray[Any], ups: NDArray[Any], G: NDArray[Any],
                forced: NDArray[Any], free: NDArray[Any]) -> NDArray[Any]:
    """Pair swaps (one step rounded down instead of up, another up instead of down), the
    best of all pairs each round, while one lowers the worst mode's residual: at most
    :data:`MAX_SWAP_ROUNDS` rounds, each vectorized over the pairs in blocks (a move of
    1400 steps has 490 000 pairs: one at a time, in Python, was minutes)."""
    ups = ups.copy()
    current = float(np.max(np.abs(state)))
    for _ in range(MAX_SWAP_ROUNDS):
        down = np.flatnonzero((ups == 1) & ~forced)       # may round down instead
        up = np.flatnonzero((ups == 0) & free)            # may round up instead
        if not down.size or not up.size:
            break
        gain_up = G[:, up]                                 # (modes, |up|)
        found: tuple[float, int, int] | None = None
        for b in range(0, down.size, SWAP_BLOCK):
            blk = down[b:b + SWAP_BLOCK]
            trial = (state[:, None, None] - G[:, blk][:, :, None] + gain_up[:, None, :])
            worst = np.max(np.abs(trial), axis=0)          # (|blk|, |up|)
            k = int(np.argmin(worst))
            sc = float(worst.flat[k])
            if sc < current and (found is None or sc < found[0]):
                found = (sc, int(blk[k // up.size]), int(up[k % up.size]))
        if found is None:
            break
        current, i, j = found
        ups[i], ups[j] = 0.0, 1.0
        state = state - G[:, i] + G[:, j]
    return ups


def least_residual_rounding(real: FloatArray, start: list[int], limit: int,
                            G: NDArray[Any], base: NDArray[Any]) -> list[int]:
    """Floor-or-ceil per step, same sum as ``start``, minimizing the worst mode's residual.

    The residual of the rounded steps is ``|base + G (alpha - real)|`` per mode
    (G, base already scaled by w), so the search is over which steps round up:
    all combinations when there are few, else pair swaps from ``start`` until
    none helps.

    Parameters
    ----------
    real : FloatArray
        The amplitudes in table units.
    start : list of int
        A rounding with the right sum (:func:`round_to_sum`).
    limit : int
        Largest |integer|.
    G : NDArray
        (frequencies, m) complex change of the end state per unit of each step.
    base : NDArray
        The unrounded end state per frequency.

    Returns
    -------
    list of int
        The rounding (``start`` when no floor/ceil choice keeps the sum).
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
    if math.comb(free.size, k) <= MAX_COMBINATIONS:
        combos = np.array(list(combinations(range(free.size), k)), dtype=np.int64)
        ups = np.zeros((max(len(combos), 1), real.size))
        ups[:, forced_up] = 1
        if k:
            rows = np.repeat(np.arange(len(combos)), k)
            ups[rows, free[combos.ravel()]] = 1
        best = ups[int(np.argmin(score(ups)))]
    else:
        best = _best_swaps(base + (err_lo + (np.asarray(start) - lo)) @ G.T,
                           (np.asarray(start) - lo).astype(float), G,
                           np.isin(np.arange(real.size), forced_up), lo_ok & hi_ok)
    return [int(x) for x in lo + best.astype(np.int64)]
