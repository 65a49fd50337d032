"""Where an external sensor's clock stands against the axis': the delay found from the data.

A sensor that logs on its own clock (a CSV from an inclinometer's logger) says
nothing of when the axis moved.  But the load's response to the axis' history
is known up to one gain a mode and signal (:mod:`msic.plant.identification.modal_input_fit`):
at the right delay ``d`` (the log's time of the history's ``t = 0``) the
record is that response plus noise; at any other the rest before the move and
the phase of every mode disagree.  So ``d`` minimises the weighted residual of
``y(t) ~ sum_i g_si r_i(t - d) + c_s`` with the modes of a free-response fit,
the gains projected out.

Search: a grid over the interval the caller can bound (the log's last sample
against the stream's tick when it was read, and the logger's latency), spaced
1/16 period of the fastest mode so that the residual's valley around the truth
(about a quarter period wide) holds grid points; then a bounded scalar
minimisation around the best one.  The joint refinement of ``d`` with the modes
and its standard error are :func:`msic.plant.identification.modal_input_fit.fit_with_input`'s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import minimize_scalar

from msic.core.profile import Profile
from msic.errors import DesignError
from msic.plant.identification.modal_input_fit import project, response_basis
from msic.types import FloatArray

__all__ = ["ClockAlignment", "align_clock"]

GRID_PER_PERIOD = 16
MAX_GRID = 4000


@dataclass(frozen=True)
class ClockAlignment:
    """The delay found, the residual there and how sharply it was found."""

    delay: float
    """The log's time of the history's t = 0, s."""
    residual_rms: FloatArray
    """(S,) per signal at that delay, in its units."""
    contrast: float
    """The weighted residual's median over the grid / its minimum: ~1 where the data do
    not say where the move was, >> 1 where they do."""
    grid: int
    """Delays tried on the grid."""


def align_clock(t: ArrayLike, y: ArrayLike, history: Profile, freqs: ArrayLike,
                zetas: ArrayLike, lo: float, hi: float,
                noise: ArrayLike | None = None) -> ClockAlignment:
    """The delay ``d`` in ``[lo, hi]`` at which the log fits the response to ``history``.

    Parameters
    ----------
    t : array_like
        The log's sample times (n,), its own clock, s.
    y : array_like
        Its signals (S, n).
    history : Profile
        The axis' accelerations from rest (its clock: t = 0 at its start).
    freqs, zetas : array_like
        The modes (a free-response fit's), rad/s and damping ratios.
    lo, hi : float
        Bounds of the delay, s.
    noise : array_like, optional
        Each signal's noise std (weights 1 / it) [each signal's rms].

    Returns
    -------
    ClockAlignment

    Raises
    ------
    DesignError
        Bounds not ordered or not finite, no mode, or a record not finite.
    """
    tt = np.asarray(t, dtype=float)
    yy = np.atleast_2d(np.asarray(y, dtype=float))
    w = np.asarray(freqs, dtype=float)
    z = np.clip(np.broadcast_to(np.asarray(zetas, dtype=float), w.shape), 0.0, 0.99)
    if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
        raise DesignError("delay bounds", f"[{lo}, {hi}]", "finite, lo <= hi")
    if w.size == 0 or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise DesignError("freqs", list(w), "at least one positive frequency")
    if yy.shape[1] != tt.size or not (np.all(np.isfinite(yy)) and np.all(np.isfinite(tt))):
        raise DesignError("record", f"{yy.shape} samples, {tt.size} times",
                          "finite signals on the record's times")
    sd = (np.sqrt(np.mean((yy - yy.mean(axis=1, keepdims=True)) ** 2, axis=1))
          if noise is None else np.asarray(noise, dtype=float))
    wt = 1.0 / np.maximum(sd, 1e-300)
    yw = yy * wt[:, None]

    def cost(d: float) -> float:
        _, r = project(response_basis(tt - d, history, w, z), yw)
        return float(np.sum(r**2))

    step = 2 * np.pi / w.max() / GRID_PER_PERIOD
    m = int(min(max(np.ceil((hi - lo) / step), 1), MAX_GRID - 1)) + 1
    grid = np.linspace(lo, hi, m)
    costs = np.array([cost(float(d)) for d in grid])
    k = int(np.argmin(costs))
    h = grid[1] - grid[0] if m > 1 else 0.0
    a, b = max(grid[k] - h, lo), min(grid[k] + h, hi)
    d = float(grid[k])
    if b > a:
        res = minimize_scalar(cost, bounds=(a, b), method="bounded",
                              options={"xatol": 1e-6 * max(1.0, 1.0 / w.max())})
        if res.fun <= costs[k]:
            d = float(res.x)
    _, r = project(response_basis(tt - d, history, w, z), yy)
    return ClockAlignment(d, np.sqrt(np.mean(r**2, axis=1)),
                          float(np.median(costs) / max(cost(d), 1e-300)), m)
