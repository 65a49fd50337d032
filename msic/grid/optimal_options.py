"""What the optimal digital command's LP imposes beyond rest, the end velocity and ``a_max``.

Every option adds linear rows (:mod:`msic.grid.optimal_rows`) on the per-tick
accelerations ``a_j``: ZVD (the paper's Eq. 12, ``dZ / dw = 0`` on the grid), a
robustness band of fractional frequency variation ``(lo, hi)`` around each
natural frequency ``w`` with residual at most ``band_tol`` there, a jerk limit
``j_max``, a velocity limit ``v_max`` during the stage (default: the end
velocity ``v_f``), and the time limit of the tick-count bisection.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msic.errors import InputError, check_positive

__all__ = ["OptimalOptions"]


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
