"""How close a pair of modes a record resolves, and how long a record closer ones need.

When a fit finds fewer modes than asked, the strongest in-band mode may be an
unresolved pair.  :func:`resolution` models it as one: two modes around it,
its decay rate, its amplitude shared equally, at the noise the fit's residual
shows and the record's sampling; the pair counts as resolved when its
separation is ``RESOLUTION`` x sqrt(s_a^2 + s_b^2), s the Cramer-Rao bounds of
its two frequencies (``msic.plant.identification.modal_fit.information``).  Bisection gives
the closest pair resolved at the record's length and the lengths that would
resolve the ``PAIR_SEPARATIONS`` closer than that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from msic.plant.identification import modal_fit, modal_order
from msic.types import FloatArray

__all__ = ["MAX_LENGTH", "PAIR_SEPARATIONS", "RESOLUTION", "Resolution", "resolution"]

RESOLUTION = 3.0
"""A pair is resolved when its separation is this many combined standard errors."""
PAIR_SEPARATIONS = (0.1, 0.05, 0.02)
"""Separations (fractions of w) of the pairs a record is sized for."""
MAX_SEPARATION = 0.3
"""The widest pair considered (fraction of w)."""
PAIR_SAMPLES, MAX_LENGTH = 20000, 64
"""The hypothetical record's most samples (sparser carry the same information) and length."""


@dataclass(frozen=True)
class Resolution:
    """What a record resolves: the closest pair now, and the length closer ones need."""

    separation: float
    """The smallest separation (fraction of w) resolved at the record's length."""
    lengths: tuple[tuple[float, float | None], ...]
    """(separation, record length s or None: not within MAX_LENGTH records) for closer ones."""


def resolution(t: FloatArray, y: FloatArray, st: modal_order.State, lo: float, hi: float,
               separations: tuple[float, ...] = PAIR_SEPARATIONS) -> Resolution | None:
    """Which pairs around the strongest in-band mode the record resolves, and at what length.

    The pair: around the mode, its decay rate (0 if it grows: an unresolved
    pair beats), its amplitude shared equally, the noise the fit's residual
    shows, the same sampling.  It is resolved when its separation is
    ``RESOLUTION`` x sqrt(s_a^2 + s_b^2), s the Cramer-Rao bounds of its two
    frequencies; the separation and the lengths are found by bisection.

    Parameters
    ----------
    t : ndarray
        Sample times, s.
    y : ndarray
        Signals, (S, n).
    st : modal_order.State
        The fit that holds too few modes.
    lo, hi : float
        Band of interest, rad/s.
    separations : tuple of float
        Separations (fractions of w) to size a record for, where closer than resolved.

    Returns
    -------
    Resolution or None
        None when no in-band mode is fitted.
    """
    inband = np.flatnonzero(~st.bad & (st.wn >= lo) & (st.wn <= hi))
    if inband.size == 0:
        return None
    i = int(inband[np.argmax(st.strength[inband])])
    S, n = y.shape
    dt = float(t[1] - t[0])
    duration = float(t[-1] - t[0])
    noise2 = st.rss / max(S * n - 2 * st.K - S * (1 + 2 * st.K), 1)
    w = float(st.wn[i])
    sig = np.full(2, max(float(st.sig[i]), 0.0))
    ab = st.lin[:, 1 + 2 * i:3 + 2 * i] / 2                    # (S, 2): a, b of each half

    def resolved(T: float, sep: float) -> bool:
        wd = w * np.array([1 - sep / 2, 1 + sep / 2])
        q = max(1, math.ceil(T / dt / PAIR_SAMPLES))           # sparser samples, same information
        tt = np.arange(0.0, T, q * dt)
        c, s = modal_fit.basis(tt, sig, wd)
        yy = (c.sum(axis=1)[:, None] * ab[:, 0] + s.sum(axis=1)[:, None] * ab[:, 1]).T
        try:
            cov = np.linalg.inv(modal_fit.information(tt, yy, sig, wd) * q / noise2)
        except np.linalg.LinAlgError:
            return False
        var = 0.0
        for j in (0, 1):
            g = np.array([sig[j], wd[j]]) / math.hypot(sig[j], wd[j])
            var += float(g @ cov[np.ix_([j, 2 + j], [j, 2 + j])] @ g)
        return var > 0 and RESOLUTION * math.sqrt(var) <= sep * w

    lo_s, hi_s = 1e-4, MAX_SEPARATION      # wider, one of the pair leaves the record's band
    for _ in range(20):
        mid = math.sqrt(lo_s * hi_s)
        lo_s, hi_s = (lo_s, mid) if resolved(duration, mid) else (mid, hi_s)
    lengths = []
    for sep in sorted((x for x in separations if x < hi_s), reverse=True) or [hi_s / 2]:
        top = duration
        while not resolved(top, sep) and top <= MAX_LENGTH * duration:
            top *= 2
        if top > MAX_LENGTH * duration:
            lengths.append((sep, None))
            continue
        bottom = top / 2
        for _ in range(8):
            mid = 0.5 * (bottom + top)
            bottom, top = (bottom, mid) if resolved(mid, sep) else (mid, top)
        lengths.append((sep, top))
    return Resolution(hi_s, tuple(lengths))
