"""Robustness: EI's virtual frequencies, the sensitivity curve, the insensitive range.

Sensitivity curve (section 4.4, Figure 13): for a designed mode ``w_i`` and a
ratio ``r`` of actual to modelled frequency, the residual amplitude that the
acceleration stage leaves in a mode at ``r w_i`` (with the design's damping),
divided by the residual of an instant velocity step to the stage's ``v_f``
at that same frequency, ``v_f / (r w_i)``.  So 0 is rest, 1 is as bad as no
shaping at all, and the "5 % tolerance" of input-shaping practice is 0.05.
Being a ratio of amplitudes at the same frequency it does not depend on the
participation factor p_i.

The insensitive range at a tolerance is the interval of ``r`` around 1 on
which that curve stays at or below the tolerance, given as the fractional
variations ``(r_lo - 1, r_hi - 1)`` (the paper's "-20 % to +30 %").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from msic.core.modal import jump_state, residual_amplitude
from msic.core.profile import Profile
from msic.errors import DesignError, check_positive
from msic.types import FloatArray

__all__ = [
    "EI_INSET", "InsensitiveRange", "ROBUST_VARIANTS", "SensitivityCurve", "ei_frequencies",
    "insensitive_range", "robust_help", "sensitivity_curve",
]

ROBUST_VARIANTS: dict[str, str] = {
    "zv": "Eq. 6-7: every modelled mode at rest",
    "zvd": "derivative rows (Eq. 12-13): the residual flat in frequency too",
    "ei": "virtual frequencies 70 % of the way (in log frequency) to the band's limits "
          "(section 4.4.2)",
}
"""The robust variants, the one registry the options, headers, validator and docs read."""


def robust_help() -> str:
    """The registry as one line of option help.

    Returns
    -------
    str
    """
    return "; ".join(f"{k}: {v}" for k, v in ROBUST_VARIANTS.items()) + "."


EI_INSET = 0.7
"""Where EI's virtual frequencies sit: ``omega (1 + lo)**EI_INSET`` and
``omega (1 + hi)**EI_INSET``, 70 % of the way (in log frequency) from the
nominal to each limit of the band.  At 1.0 they sit on the limits, as in the
paper's Figure 13(b); there the residual between the zeros peaks far above a
5 % tolerance for a wide band (measured for w = pi, band -30 %/+50 %, each at
its fastest tau_a: 33 % of the band under 5 % at the limits, 79 % at 0.7)."""


def ei_frequencies(omega: float, band: tuple[float, float] = (-0.3, 0.5),
                   inset: float = EI_INSET) -> FloatArray:
    """EI's two virtual frequencies (section 4.4.2) for a nominal ``omega`` and a band
    of fractional variation ``(lo, hi)``: ``band=(-0.3, 0.5)`` means the real
    frequency lies in ``[0.7 omega, 1.5 omega]``.  See :data:`EI_INSET`.

    Parameters
    ----------
    omega : float
        Nominal frequency, rad/s.
    band : (lo, hi)
        Fractional variation, lo < 0 < hi.
    inset : float
        Fraction of the way (in log frequency) to the band's limits.

    Returns
    -------
    ndarray
        The two virtual frequencies, rad/s.

    Raises
    ------
    InputError
        ``omega`` not positive.
    DesignError
        A band that does not bracket 0 or reaches -100 %, or an inset outside (0, 1].
    """
    omega = check_positive("omega", omega, "rad/s")
    lo, hi = (float(b) for b in band)
    if not (np.isfinite(lo) and np.isfinite(hi) and -1 < lo < 0 < hi):
        raise DesignError("band", [lo, hi], "fractions lo, hi with -1 < lo < 0 < hi, "
                          "e.g. -0.3,0.5 for -30 %/+50 %")
    if not 0 < inset <= 1:
        raise DesignError("inset", inset, "a fraction in (0, 1] of the way to the band's limits")
    return np.array([omega * (1 + lo) ** inset, omega * (1 + hi) ** inset])


@dataclass(frozen=True)
class SensitivityCurve:
    """Normalized residual per designed mode (rows) against frequency ratio (columns)."""

    ratios: FloatArray
    freqs: FloatArray
    residual: FloatArray


def sensitivity_curve(profile: Profile, freqs: ArrayLike, ratios: ArrayLike,
                      zetas: ArrayLike | None = None, v_ref: float | None = None
                      ) -> SensitivityCurve:
    """The curve of the module docstring, vectorized over modes x ratios x steps.

    Parameters
    ----------
    profile : Profile
        The command (usually its acceleration stage).
    freqs : array_like
        Modelled frequencies, rad/s.
    ratios : array_like
        Actual / modelled frequency ratios.
    zetas : array_like, optional
        Damping ratios [0].
    v_ref : float, optional
        Reference velocity, m/s [the profile's peak].

    Returns
    -------
    SensitivityCurve

    Raises
    ------
    DesignError
        ``v_ref`` or a ratio not positive.
    """
    w = np.atleast_1d(np.asarray(freqs, float))
    r = np.atleast_1d(np.asarray(ratios, float))
    if np.any(~np.isfinite(r) | (r <= 0)):
        raise DesignError("ratios", "non-positive or non-finite ratio", "ratios > 0")
    z = np.zeros_like(w) if zetas is None else np.broadcast_to(np.asarray(zetas, float), w.shape)
    v = profile.v_end if v_ref is None else v_ref
    if not v > 0:
        raise DesignError("v_ref", v, "a positive reference velocity (the stage's v_f)")
    wa = w[:, None] * r[None, :]
    za = np.broadcast_to(z[:, None], wa.shape)
    times, sizes = profile.jumps()
    q, qd = jump_state(times, sizes, wa, za, float(profile.t[-1]))
    res = residual_amplitude(q, qd, wa, za) * wa / v
    return SensitivityCurve(r, w, res)


@dataclass(frozen=True)
class InsensitiveRange:
    """Fractional variations ``lo <= 0 <= hi`` with residual <= ``tol``.

    ``lo_bounded``/``hi_bounded`` are False where the curve stayed under the
    tolerance up to the scanned limit (then ``lo``/``hi`` is that limit).
    """

    lo: float
    hi: float
    tol: float
    lo_bounded: bool
    hi_bounded: bool

    @property
    def width(self) -> float:
        return self.hi - self.lo


def insensitive_range(profile: Profile, omega: float, tol: float = 0.05,
                      zeta: float = 0.0, v_ref: float | None = None,
                      r_min: float = 0.05, r_max: float = 5.0, n: int = 4001) -> InsensitiveRange:
    """Interval around ratio 1 where the curve of ``omega`` is <= ``tol``, edges to 1e-9.

    Parameters
    ----------
    profile : Profile
    omega : float
        Modelled frequency, rad/s.
    tol : float
        Residual tolerance (0.05: 5 %).
    zeta : float
        Damping ratio.
    v_ref : float, optional
        Reference velocity, m/s.
    r_min, r_max : float
        Ratios scanned.
    n : int
        Scan points.

    Returns
    -------
    InsensitiveRange

    Raises
    ------
    InputError
        ``tol`` or ``omega`` not positive.
    """
    from scipy.optimize import brentq
    tol = check_positive("tol", tol)

    def f(r: float) -> float:
        return float(sensitivity_curve(profile, [omega], [r], [zeta], v_ref).residual[0, 0]) - tol

    if f(1.0) > 0:
        return InsensitiveRange(0.0, 0.0, tol, True, True)
    lo_r = np.geomspace(1.0, r_min, n)
    hi_r = np.geomspace(1.0, r_max, n)
    curve = sensitivity_curve(profile, [omega], np.concatenate((lo_r, hi_r)), [zeta], v_ref)
    g_lo, g_hi = curve.residual[0, :n] - tol, curve.residual[0, n:] - tol

    def edge(rs: FloatArray, g: FloatArray) -> tuple[float, bool]:
        out = np.flatnonzero(g > 0)
        if not out.size:
            return float(rs[-1]), False
        j = out[0]
        return float(brentq(f, rs[j - 1], rs[j], xtol=1e-12)), True

    lo, lo_b = edge(lo_r, g_lo)
    hi, hi_b = edge(hi_r, g_hi)
    return InsensitiveRange(lo - 1.0, hi - 1.0, tol, lo_b, hi_b)
