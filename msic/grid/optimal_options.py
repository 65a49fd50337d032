"""What the optimal digital command's LP imposes beyond rest, the end velocity and ``a_max``.

Every option adds linear rows (:mod:`msic.grid.optimal_rows`) on the per-tick
accelerations ``a_j``: ZVD (the paper's Eq. 12, ``dZ / dw = 0`` on the grid), a
robustness band of fractional frequency variation ``(lo, hi)`` around each
natural frequency ``w`` with residual at most ``band_tol`` there, a jerk limit
``j_max``, a velocity limit ``v_max`` during the stage (default: the end
velocity ``v_f``), the time limit of the tick-count bisection, and bounds on the
crane model's outputs at every tick (:class:`SpillBound`: the wall elevation
``|eta| <= eta_max`` and the swing ``|theta| <= theta_max`` during the move).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from msic.errors import DesignError, InputError, check_positive
from msic.types import FloatArray

__all__ = ["SPILL_MARGIN", "SPILL_TICK_FACTOR", "WALL_GUARD_MODES", "OptimalOptions",
           "SpillBound"]

SPILL_MARGIN = 1e-6
"""The LP's output rows impose bound (1 - SPILL_MARGIN); a command passes with its exact
per-tick outputs (closed form) at most the bound itself."""
WALL_GUARD_MODES = 2
"""Sloshing modes beyond a crane model that a bound on the wall holds on too by default
(``msic-codegen --bound-modes all``, ``msic compare --spill-curve``): a bound on a
truncated model alone is met exactly there and exceeded with two more modes (the
time-optimal command's switching pours into them: 10-30 % over at 0.3-0.7 mm)."""

SPILL_TICK_FACTOR = 4.0
"""The bounded search looks up to this many times the unbounded optimum's ticks: any
bound > 0 is met by a slow enough command (the outputs scale with the acceleration), so
"feasible" means within this many ticks."""


@dataclass(frozen=True)
class SpillBound:
    """|eta| <= eta_max and |theta| <= theta_max at every tick of the move, on the modes.

    The crane model's Eq. 1 per designed mode i: ``q_i'' + 2 zeta_i w_i q_i' +
    w_i^2 q_i = p_i u''``, ``eta = sum_i eta_i q_i`` (the wall elevation relative
    to the container, m), ``theta = sum_i theta_i q_i`` (rad); ``p``, ``eta``,
    ``theta`` are one per mode, in the order of the command's frequencies.

    Raises
    ------
    InputError
        Neither bound, a bound not positive, or coefficients not finite, of unequal
        lengths, or missing for a bound given.
    """

    p: tuple[float, ...]
    eta: tuple[float, ...] | None = None
    theta: tuple[float, ...] | None = None
    eta_max: float | None = None
    """m; None: no bound on eta."""
    theta_max: float | None = None
    """rad; None: no bound on theta."""
    tick_factor: float = SPILL_TICK_FACTOR
    max_ticks: int | None = None
    """At most this many ticks (a move's stage: d / v_max, so that it can cruise)."""
    distance: float | None = None
    """The move's distance (m) that set ``max_ticks``, for the error a stage too long for it
    gets."""

    def __post_init__(self) -> None:
        if self.eta_max is None and self.theta_max is None:
            raise InputError("eta_max", None, "a bound on eta (m) or theta (rad)")
        n = len(self.p)
        for name, bound, coef in (("eta_max", self.eta_max, self.eta),
                                  ("theta_max", self.theta_max, self.theta)):
            if bound is None:
                continue
            check_positive(name, bound, "m" if name == "eta_max" else "rad")
            if coef is None or len(coef) != n:
                raise DesignError(name, bound, "a crane model's output coefficient and "
                                  "participation for every designed mode")
        vals = np.concatenate([np.asarray(v, float) for v in (self.p, self.eta or (),
                                                               self.theta or ())])
        if n == 0 or not np.all(np.isfinite(vals)):
            raise InputError("p", self.p, "finite participation and output coefficients")
        check_positive("tick_factor", self.tick_factor)

    @classmethod
    def of(cls, model: Any, eta_max: float | None = None, theta_max: float | None = None,
           n_modes: int | None = None) -> SpillBound:
        """The bounds on a modal model's lowest ``n_modes`` modes (its p, eta_rel, theta).

        Parameters
        ----------
        model : ModalModel
            :mod:`msic.plant.model.slosh_model`'s model (any object with ``p``,
            ``eta_rel`` and ``theta`` per mode).
        eta_max, theta_max : float or None
            Bounds, m and rad.
        n_modes : int or None
            Modes the command is designed from (default: all of the model's).

        Returns
        -------
        SpillBound
        """
        k = slice(0, n_modes)
        return cls(tuple(float(x) for x in np.asarray(model.p)[k]),
                   tuple(float(x) for x in np.asarray(model.eta_rel)[k]),
                   tuple(float(x) for x in np.asarray(model.theta)[k]), eta_max, theta_max)

    def outputs(self) -> list[tuple[str, FloatArray, float]]:
        """(name, coefficient per mode, bound) of each bounded output.

        Returns
        -------
        list of (str, FloatArray, float)
            ``eta`` then ``theta``, those with a bound.
        """
        out = []
        if self.eta_max is not None and self.eta is not None:
            out.append(("eta", np.asarray(self.eta, float), float(self.eta_max)))
        if self.theta_max is not None and self.theta is not None:
            out.append(("theta", np.asarray(self.theta, float), float(self.theta_max)))
        return out


@dataclass(frozen=True)
class OptimalOptions:
    """What the LP imposes beyond rest of the modes, the end velocity and |a| <= a_max.

    Raises
    ------
    InputError
        A band that is not ``-1 < lo <= 0 <= hi`` (``lo < hi``), ``band_tol``,
        ``j_max``, ``v_max`` or ``time_limit`` not positive, ``band_samples``
        below 2 or ``band_sides`` below 3.
    """

    zvd: bool = False
    band: tuple[float, float] | tuple[tuple[float, float], ...] | None = None
    """Fractional frequency variation (lo, hi), e.g. (-0.2, 0.3), for every mode, or one
    (lo, hi) per mode; None: no band."""
    band_tol: float = 0.05
    band_samples: int = 41
    """Frequencies per mode across its band (both ends included) at which the tolerance is
    imposed and checked."""
    band_sides: int = 4
    """Directions at each band's two ends the LP starts with (an outer polygon); tangent
    cuts are added wherever a solution's residual exceeds the tolerance."""
    j_max: float | None = None
    v_max: float | None = None
    """Velocity limit during the stage (default: v_f)."""
    time_limit: float = 30.0
    """Seconds for the whole bisection."""
    spill: SpillBound | None = None
    """Bounds on the crane model's eta and theta at every tick of the move; None: none."""

    def __post_init__(self) -> None:
        if self.band is not None:
            for lo, hi in self.bands(None):
                if not (np.isfinite(lo) and np.isfinite(hi) and -1 < lo <= 0 <= hi
                        and hi > lo):
                    raise InputError("band", [lo, hi],
                                     "fractions lo, hi with -1 < lo <= 0 <= hi")
            check_positive("band_tol", self.band_tol)
            if not (isinstance(self.band_samples, int) and self.band_samples >= 2):
                raise InputError("band_samples", self.band_samples, "an integer >= 2")
            if not (isinstance(self.band_sides, int) and self.band_sides >= 3):
                raise InputError("band_sides", self.band_sides, "an integer >= 3")
        if self.j_max is not None:
            check_positive("j_max", self.j_max, "m/s^3")
        if self.v_max is not None:
            check_positive("v_max", self.v_max, "m/s")
        check_positive("time_limit", self.time_limit, "s")

    def bands(self, n_modes: int | None) -> list[tuple[float, float]]:
        """The band of each mode.

        Parameters
        ----------
        n_modes : int or None
            Modes to give a band each; None: as many as given.

        Returns
        -------
        list of (float, float)
            ``(lo, hi)`` per mode; empty without a band.

        Raises
        ------
        InputError
            A band that is not (lo, hi) or one (lo, hi) per mode.
        """
        if self.band is None:
            return []
        b = self.band
        try:
            if np.ndim(b) == 1 and len(b) == 2:
                pairs = [(float(b[0]), float(b[1]))] * (n_modes or 1)
            else:
                pairs = [(float(lo), float(hi)) for lo, hi in b]
        except (TypeError, ValueError):
            raise InputError("band", b, "(lo, hi) fractions, or one (lo, hi) per mode") from None
        if n_modes is not None and len(pairs) != n_modes:
            raise InputError("band", b, f"one (lo, hi) for all modes or one per mode ({n_modes})")
        return pairs
