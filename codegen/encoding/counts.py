"""The move in drive counts: int32 step amplitudes whose integer playback ends on the target.

A drive in counts (``counts_per_m`` = C counts per metre) takes the
acceleration stage's step amplitudes ``A_k`` (Eq. 2, m/s^2, step k held
``L_k`` ticks at ``rate``) as integers ``alpha_k`` in 1/Q count/tick^2, so
that playback is integer adds (:class:`CountsEncoding`) and the move of
distance d ends on the target count ``P = round(d C)`` at zero velocity.

Rounding each setpoint to a count is an input error of up to half a count,
compared here with the smallest residual an unshaped move would leave,
``v_cruise / w_max`` (:func:`count_resolution`, the project's normalization
of every residual: amplitude * w / v_cruise).

Pure functions and frozen dataclasses; nothing here does I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from msic.errors import DesignError, InputError, check_positive
from msic.grid.tick_timing import QuantizedDesign
from msic.types import FloatArray
from msic_codegen.encoding.count_rounding import (
    design_state,
    least_residual_rounding,
    round_to_sum,
    round_to_weighted_sum,
    unit_responses,
)

__all__ = ["ALPHA_LIMIT", "INT32_MAX", "MIN_ALPHA_BITS", "POS_LIMIT", "RESOLUTION_LIMIT",
           "CountsEncoding", "check_position_scale", "check_resolution", "count_resolution",
           "encode_counts", "target_counts"]

INT32_MAX = 2**31 - 1
"""A drive's position objects (0x607A, 0x6064) and the table's arrays are int32."""
ALPHA_LIMIT = INT32_MAX - 64
"""Largest |acceleration| in table units, so it and its negation fit int32."""
POS_LIMIT = 2**61
"""Largest |position| in 1/(2Q) counts, leaving int64 headroom for overshoot and 2v + a."""
RESOLUTION_LIMIT = 0.01
"""Half a count may be at most this fraction of the smallest unshaped residual v / w."""
MIN_ALPHA_BITS = 20
"""The binding step must use at least this many bits of its int32 (else the steps round)."""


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
        """The integer steps back in m/s^2 at ``rate`` Hz."""
        return np.asarray(self.accel_q, dtype=float) * (rate**2 / (self.q_scale
                                                                  * self.counts_per_m))

    def resolution(self) -> float:
        """Relative size of one unit of the binding step (its rounding is below half)."""
        return 1.0 / max(abs(a) for a in self.accel_q)


def check_position_scale(counts_per_m: float, distance: float) -> float:
    """``counts_per_m`` if the distance in counts fits a drive's int32 position.

    Parameters
    ----------
    counts_per_m : float
        C, counts per metre.
    distance : float
        d, m (positive).

    Returns
    -------
    float
        C as a float.

    Raises
    ------
    InputError
        C not positive, or ``C d`` above :data:`INT32_MAX`.
    """
    c = check_positive("counts_per_m", counts_per_m, "counts/m")
    if c * distance > INT32_MAX:
        raise InputError("counts_per_m", c, f"at most {INT32_MAX / distance:.6g} counts/m, so "
                         f"the {distance:g} m target fits a drive's int32 position "
                         f"({INT32_MAX} counts)")
    return c


def target_counts(distance: float, counts_per_m: float) -> int:
    """The distance in whole counts (the move is designed for exactly this many).

    Parameters
    ----------
    distance : float
        d, m.
    counts_per_m : float
        C, counts per metre.

    Returns
    -------
    int
        P = round(d C).

    Raises
    ------
    InputError
        C not positive, P below 1 or above :data:`INT32_MAX`.
    """
    c = check_positive("counts_per_m", counts_per_m, "counts/m")
    p = round(distance * c)
    if p < 1:
        raise InputError("counts_per_m", c, f"at least {1 / distance:.6g} counts/m",
                         f"distance={distance:g} m is less than one count")
    if p > INT32_MAX:
        raise InputError("counts_per_m", c, f"at most {INT32_MAX / distance:.6g} counts/m",
                         f"the target {p} counts does not fit an int32 position")
    return int(p)


def count_resolution(counts_per_m: float, freqs: FloatArray, v_cruise: float) -> float:
    """Half a count as a fraction of the smallest unshaped residual ``v_cruise / w_max``.

    Parameters
    ----------
    counts_per_m : float
        C, counts per metre.
    freqs : FloatArray
        The modes, rad/s.
    v_cruise : float
        m/s.

    Returns
    -------
    float
        ``0.5 / C / (v_cruise / max w)``.
    """
    return 0.5 / counts_per_m / (v_cruise / float(np.max(freqs)))


def check_resolution(counts_per_m: float, freqs: FloatArray, v_cruise: float) -> float:
    """:func:`count_resolution`, refused above :data:`RESOLUTION_LIMIT` (1 %).

    Rounding each setpoint to a count moves the jib by up to half a count; a
    mode sees that as an input error of that size, so it must be small next to
    the oscillation an unshaped move would leave, ``v / w``.

    Parameters
    ----------
    counts_per_m, freqs, v_cruise
        As for :func:`count_resolution`.

    Returns
    -------
    float
        The fraction.

    Raises
    ------
    DesignError
        Half a count is more than 1 % of ``v / w_max`` for this move.
    """
    w = float(np.max(freqs))
    scale = v_cruise / w
    frac = count_resolution(counts_per_m, freqs, v_cruise)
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


def encode_counts(qd: QuantizedDesign, counts_per_m: float,
                  target: int | None = None) -> CountsEncoding:
    """The design as int32 step amplitudes in counts (see :class:`CountsEncoding`).

    Q is as large as int32 (the steps) and int64 (the position, 2 Q P) allow, so
    the steps keep ~31 bits; designs that end exactly also get the divisibility
    that makes the integer playback end on P.

    Parameters
    ----------
    qd : QuantizedDesign
        The move on the tick grid.
    counts_per_m : float
        C, counts per metre.
    target : int, optional
        P, counts [``round(d C)``].

    Returns
    -------
    CountsEncoding
        Q, the alpha_k and P.

    Raises
    ------
    InputError
        C not positive, or P out of int32 range.
    DesignError
        No Q fits int32 and keeps :data:`MIN_ALPHA_BITS` bits in the binding step.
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
        alpha = round_to_weighted_sum(real, u, total, a_lim)
    else:
        alpha = round_to_sum(real, total, a_lim)
        if total is not None:
            # each step may round either way (the sum fixed): the way that leaves least residual
            unit = rate**2 / (q * c)                     # m/s^2 per unit of accel_q
            w = qd.modes.freqs[:, None]                # residuals are compared as amp * w
            alpha = least_residual_rounding(real, alpha, a_lim, unit_responses(qd) * unit * w,
                                            design_state(qd) * w[:, 0])
    return CountsEncoding(c, q, tuple(alpha), p)
