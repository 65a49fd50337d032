"""The drive's tick grid: its rate, the phases of a move in whole ticks, the design on it.

A drive plays setpoints every ``1 / rate`` seconds.  A rest-to-rest move on
that grid (:class:`QuantizedDesign`) is the MSIC's acceleration stage of ``m``
steps (Eq. 2: step k holds amplitude ``A_k`` for ``L_k`` ticks; ``tau_a`` is
the stage's length), a cruise at ``v_cruise`` of whole ticks, and the stage
negated (:mod:`msic.core.move`); ``T`` is the whole move.  :class:`TickTiming`
derives the phase lengths, :func:`check_rate` and :func:`check_nyquist` refuse
grids no drive plays or that alias a mode ``w_i`` (rad/s).

Pure functions and frozen dataclasses; nothing here does I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from msic.core.design import DesignModes
from msic.core.profile import Profile
from msic.errors import DesignError, InputError
from msic.types import FloatArray

__all__ = ["ENDS_EXACTLY", "MAX_PLAYBACK_TICKS", "MAX_RATE", "MAX_TICKS",
           "MIN_SAMPLES_PER_PERIOD", "REL_TOL", "QuantizedDesign", "TickTiming", "check_nyquist",
           "check_rate", "samples_per_period", "sparse_frequencies", "tick_cost_bound"]

MAX_RATE = 1_000_000
"""Above 1 MHz no drive plays setpoints; the tick counts would also outgrow int32."""
MAX_TICKS = 2**31 - 1
MAX_PLAYBACK_TICKS = 10_000_000
"""Moves longer than this many ticks are refused: their playback would not fit in memory."""
MIN_SAMPLES_PER_PERIOD = 10.0
"""Below this many samples per period a frequency is warned about."""
REL_TOL = 1e-12
"""Slack when comparing tick counts computed in floating point with whole numbers."""
ENDS_EXACTLY = ("exact", "optimal")
"""Quantizations whose move ends exactly at the distance, at rest (not 'round')."""


def check_rate(rate: object) -> int:
    """The drive's sample rate as an int.

    Parameters
    ----------
    rate : object
        Hz, as given (a number or its text).

    Returns
    -------
    int
        The rate in Hz.

    Raises
    ------
    InputError
        Not a whole number of Hz between 1 and :data:`MAX_RATE`.
    """
    allowed = f"a positive whole number of Hz (the drive's sample rate), at most {MAX_RATE}"
    if isinstance(rate, bool):
        raise InputError("rate", rate, allowed)
    if isinstance(rate, str):
        try:
            value = float(rate.strip())
        except ValueError:
            raise InputError("rate", rate, allowed) from None
    else:
        try:
            value = float(rate)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise InputError("rate", rate, allowed) from None
    if not (math.isfinite(value) and value == int(value) and 1 <= value <= MAX_RATE):
        raise InputError("rate", rate, allowed)
    return int(value)


def samples_per_period(rate: int, freqs: FloatArray) -> FloatArray:
    """Ticks per oscillation period.

    Parameters
    ----------
    rate : int
        Hz.
    freqs : FloatArray
        Frequencies ``w_i``, rad/s.

    Returns
    -------
    FloatArray
        ``2 pi rate / w_i``.
    """
    return 2 * np.pi * rate / np.asarray(freqs, dtype=float)


def check_nyquist(rate: int, freqs: FloatArray, name: str = "rate") -> None:
    """Refuse a rate at or below twice a frequency (it would be above Nyquist).

    Parameters
    ----------
    rate : int
        Hz.
    freqs : FloatArray
        Frequencies, rad/s.
    name : str
        The parameter blamed in the error.

    Raises
    ------
    DesignError
        Some ``w_i`` has at most 2 samples per period.
    """
    w = np.asarray(freqs, dtype=float)
    spp = samples_per_period(rate, w)
    bad = np.flatnonzero(spp <= 2.0)
    if bad.size:
        wb = float(w[bad].max())
        need = math.floor(wb / np.pi) + 1
        raise DesignError(name, rate, f"a sample rate above twice every frequency: at least "
                          f"{need} Hz", f"{wb:.6g} rad/s = {wb / (2 * np.pi):.6g} Hz is above "
                          f"the Nyquist frequency {rate / 2:g} Hz")


def sparse_frequencies(rate: int, freqs: FloatArray) -> list[tuple[float, float]]:
    """The frequencies sampled fewer than :data:`MIN_SAMPLES_PER_PERIOD` times a period.

    Parameters
    ----------
    rate : int
        Hz.
    freqs : FloatArray
        Frequencies, rad/s.

    Returns
    -------
    list of (float, float)
        (w, samples per period) of each.
    """
    w = np.asarray(freqs, dtype=float)
    spp = samples_per_period(rate, w)
    return [(float(a), float(b)) for a, b in zip(w, spp, strict=True)
            if b < MIN_SAMPLES_PER_PERIOD]


def tick_cost_bound(T_continuous: float, rate: int, m: int, limited_by: str) -> int:
    """Ticks a tick-exact move should take at most: ``ceil(T rate) + m``, or ``+ 2 m``.

    Parameters
    ----------
    T_continuous : float
        The continuous move's T, s.
    rate : int
        Hz.
    m : int
        Steps per stage.
    limited_by : str
        What limits the continuous move: 'v_max' (a cruise absorbs the rounding of
        one stage) or anything else (both stages round).

    Returns
    -------
    int
        The bound, ticks.
    """
    extra = m if limited_by == "v_max" else 2 * m
    return math.ceil(T_continuous * rate * (1 - REL_TOL)) + extra


class TickTiming:
    """Phase lengths in ticks, from ``rate``, ``step_lengths`` and ``ticks_cruise``."""

    rate: int
    step_lengths: tuple[int, ...]
    ticks_cruise: int

    @property
    def m(self) -> int:
        """Number of steps."""
        return len(self.step_lengths)

    @property
    def step_ticks(self) -> int:
        """Ticks per step when all steps are equal (always for 'exact'), else 0."""
        return self.step_lengths[0] if len(set(self.step_lengths)) == 1 else 0

    @property
    def ticks_accel(self) -> int:
        """Ticks of the acceleration stage (tau_a rate)."""
        return int(sum(self.step_lengths))

    @property
    def ticks_total(self) -> int:
        """Ticks of the whole move (T rate)."""
        return 2 * self.ticks_accel + self.ticks_cruise

    @property
    def tau_a(self) -> float:
        """The acceleration stage, s."""
        return self.ticks_accel / self.rate

    @property
    def T(self) -> float:
        """The whole move, s."""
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
        """Whether the move ends exactly at the distance, at rest."""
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
        return tick_cost_bound(self.T_continuous, self.rate, self.m, self.limited_by)

    @cached_property
    def profile(self) -> Profile:
        """The move as a piecewise-constant acceleration, breakpoints on whole ticks."""
        L = np.asarray(self.step_lengths)
        edges_up = np.concatenate(([0], np.cumsum(L)))
        start_down = self.ticks_accel + self.ticks_cruise
        ticks = np.concatenate((edges_up, start_down + edges_up))
        acc = np.concatenate((self.amplitudes, [0.0], -self.amplitudes))
        return Profile(ticks / self.rate, acc)
