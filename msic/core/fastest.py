"""The fastest MSIC: the smallest ``tau_a`` with every |A_k| <= ``a_max`` (section 2.2).

``g(tau_a) = max_k |A_k(tau_a)|`` is not monotonic: it has local minima (and
poles where Eq. 6 is singular), so a feasible window can open and close again.
The search therefore

1. scans upward from the rigid-body bound ``v_f / a_max`` (no command can
   reach ``v_f`` sooner) on a grid far finer than the fastest entry of ``M``
   varies (1/128 of the shortest design period),
2. looks inside every local minimum of the scan that comes near ``a_max``
   with a bounded minimization, so a window narrower than the grid is not
   stepped over,
3. refines the first crossing into feasibility by Brent's method to 1e-9 s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from msic.core.design import (
    DesignModes,
    StepCommand,
    amplitudes_batch,
    design_modes,
    design_steps,
)
from msic.errors import DesignError, InfeasibleError, InputError, check_positive

__all__ = [
    "CHUNK", "FastestResult", "GRID_PER_PERIOD", "MAX_EVALS", "MAX_SPAN_PERIODS", "TAU_LO_RANGE",
    "MAGNITUDE_RANGE", "check_limits", "check_magnitude", "fastest_tau_a",
]

GRID_PER_PERIOD = 128
CHUNK = 256
MAX_SPAN_PERIODS = 400.0
MAX_EVALS = 2_000_000
"""Trial lengths scanned at most (a few seconds): the search is bounded whatever the input."""
TAU_LO_RANGE = (1e-6, 1e5)
"""v_f / a_max, s: the time to cruise at a_max that the designer takes."""
MAGNITUDE_RANGE = (1e-9, 1e9)
"""a_max (m/s^2), v_max (m/s) and the distance d (m): beyond these, products of them
under- or overflow double precision (a cruise velocity of 0, a time of inf)."""


def check_magnitude(name: str, value: float, unit: str) -> float:
    """``value`` positive and within ``MAGNITUDE_RANGE``, else an InputError naming ``name``.

    Parameters
    ----------
    name : str
        The input's name, for the error.
    value : float
        The value checked.
    unit : str
        Its unit, for the error (e.g. ``"m/s"``).

    Returns
    -------
    float
        ``value`` as a float.
    """
    x = check_positive(name, value, unit)
    lo, hi = MAGNITUDE_RANGE
    if not lo <= x <= hi:
        raise InputError(name, value, f"{lo:g} to {hi:g} {unit}")
    return x


@dataclass(frozen=True)
class FastestResult:
    """The fastest command and how it was found."""

    command: StepCommand
    tau_a: float
    binding_step: int
    evaluations: int


def check_limits(a_max: float, v: float) -> float:
    """v / a_max, the time to reach v at a_max, refused outside TAU_LO_RANGE (every command
    built from such limits would be sampled or scanned beyond any memory or time).

    Parameters
    ----------
    a_max : float
        Acceleration limit, m/s^2.
    v : float
        Velocity to reach, m/s.

    Returns
    -------
    float
        ``v / a_max``, s.

    Raises
    ------
    InputError
        A limit not positive.
    DesignError
        ``v / a_max`` outside ``TAU_LO_RANGE``.
    """
    a_max = check_magnitude("a_max", a_max, "m/s^2")
    v = check_magnitude("v_max", v, "m/s")
    tau_lo = v / a_max
    if not TAU_LO_RANGE[0] <= tau_lo <= TAU_LO_RANGE[1]:
        raise DesignError("a_max/v_max", f"{a_max:g}/{v:g}", f"limits that reach the "
                          f"velocity at a_max in {TAU_LO_RANGE[0]:g} s to "
                          f"{TAU_LO_RANGE[1]:g} s (v / a_max is {tau_lo:.3g} s)")
    return tau_lo


def _peak(dm: DesignModes, taus: ArrayLike, v_f: float) -> np.ndarray:
    amps = amplitudes_batch(dm, taus, v_f)
    g = np.max(np.abs(amps), axis=-1)
    return np.where(np.isfinite(g), g, np.inf)


def fastest_tau_a(freqs: ArrayLike | DesignModes, a_max: float, v_f: float,
                  zetas: ArrayLike | None = None, zvd_modes: ArrayLike | str | None = None,
                  virtual: ArrayLike | None = None, tol: float = 1e-9) -> FastestResult:
    """Smallest ``tau_a`` whose MSIC keeps |A_k| <= ``a_max`` while reaching ``v_f``.

    Parameters
    ----------
    freqs : array_like or DesignModes
        Natural frequencies w_i (rad/s), or modes already assembled.
    a_max : float
        Acceleration limit, m/s^2.
    v_f : float
        Velocity the stage reaches, m/s.
    zetas, zvd_modes, virtual
        As for :func:`msic.core.design.design_modes`.
    tol : float
        Relative tolerance on tau_a.

    Returns
    -------
    FastestResult

    Raises
    ------
    InputError
        A limit not positive.
    InfeasibleError
        No stage within the scanned span keeps |A_k| <= a_max.
    """
    from scipy.optimize import brentq, minimize_scalar  # lazy: keeps CLI start-up short

    dm = freqs if isinstance(freqs, DesignModes) else design_modes(freqs, zetas, zvd_modes,
                                                                      virtual)
    a_max = check_positive("a_max", a_max, "m/s^2")
    v_f = check_positive("v_f", v_f, "m/s")
    tau_lo = check_limits(a_max, v_f)
    period_min = 2 * np.pi / float(dm.freqs.max())
    period_max = 2 * np.pi / float(dm.freqs.min())
    # below a tenth of the fastest period the limit hardly binds: no finer grid than that
    h = min(period_min, max(tau_lo, 0.1 * period_min)) / GRID_PER_PERIOD
    tau_stop = tau_lo + MAX_SPAN_PERIODS * max(period_max, tau_lo)
    evals = 0

    def f(tau: float) -> float:
        return float(_peak(dm, [tau], v_f)[0]) - a_max

    start = tau_lo
    prev_tail: tuple[float, float] | None = None     # last grid point of the previous chunk
    while start < tau_stop:
        if evals >= MAX_EVALS:
            raise InfeasibleError("a_max", a_max, f"an acceleration limit an MSIC of length "
                                  f"<= {start:.3g} s keeps while reaching v_f={v_f:g} m/s (the "
                                  f"search stops after {MAX_EVALS:.0e} trial lengths)")
        taus = start + h * np.arange(CHUNK)
        g = _peak(dm, taus, v_f) - a_max
        evals += taus.size
        if prev_tail is not None:
            taus = np.concatenate(([prev_tail[0]], taus))
            g = np.concatenate(([prev_tail[1]], g))
        feas = np.flatnonzero(g <= 0)
        first = feas[0] if feas.size else taus.size
        # a window narrower than the grid shows as a local minimum close to the limit
        inner = np.arange(1, min(first, taus.size - 1))
        lm = inner[(g[inner] <= g[inner - 1]) & (g[inner] <= g[inner + 1])
                   & (g[inner] < 0.5 * a_max)]
        for i in lm:
            res = minimize_scalar(f, bounds=(taus[i - 1], taus[i + 1]), method="bounded",
                                  options={"xatol": tol})
            evals += int(res.nfev)
            if res.fun <= 0:
                tau = brentq(f, taus[i - 1], res.x, xtol=tol) if f(taus[i - 1]) > 0 else res.x
                return _result(dm, tau, a_max, v_f, evals, f)
        if feas.size:
            j = feas[0]
            if j == 0:
                tau = taus[0]
            else:
                tau = brentq(f, taus[j - 1], taus[j], xtol=tol)
            return _result(dm, tau, a_max, v_f, evals, f)
        prev_tail = (taus[-1], g[-1])
        start = taus[-1] + h
    raise InfeasibleError("a_max", a_max,
                          f"an acceleration limit some MSIC of length <= {tau_stop:.3g} s "
                          f"can keep while reaching v_f={v_f:g} m/s")


def _result(dm: DesignModes, tau: float, a_max: float, v_f: float, evals: int, f) -> FastestResult:
    # brentq's root can sit a hair on the infeasible side; step to the feasible one
    for _ in range(60):
        if f(tau) <= 1e-12 * a_max:
            break
        tau += 1e-10 * max(tau, 1.0)
    cmd = design_steps(dm, tau, v_f)
    return FastestResult(cmd, float(tau), cmd.binding_step, evals)
