"""The model order of a modal fit: which modes a record holds, close pairs included.

The matrix pencil (:func:`msic.plant.modal_fit.pencil`) gives the starting
poles, but two modes closer than about one FFT bin (2 pi / T) on a noisy
record often come out of it as one pole, and a fit started there stays with
one mode halfway between them.  Three steps make the order robust:

1. :func:`pencil_poles`: the pencil sees the whole record, decimated (the
   record's Kaiser anti-alias FIR, :func:`msic.plant.record.decimate`) to at
   most ``PENCIL_SAMPLES`` samples, instead of only the leading
   ``PENCIL_SAMPLES`` samples of a long record (those still give the poles
   above the decimated copy's band);
2. :func:`significant_fit`: the nonlinear fit, modes whose amplitude is below
   ``SIGNIFICANCE`` standard errors (or too damped) dropped one at a time;
3. :func:`grow`: each in-band mode is split into two at +-delta/2 for several
   delta (a fraction of a bin to one bin: a multi-start), every split refitted,
   and the best K + 1 mode fit is kept when the Bayesian information
   criterion prefers it, S N ln(RSS_K / RSS_K+1) > (2 + 2 S) ln(S N) (S signals
   of N samples, 2 + 2 S parameters a mode), and all its modes are
   significant; repeated while it improves.

When fewer modes are found than asked, :func:`needed_duration` estimates the
record length that would resolve them, from the best rejected split: its
frequency errors fall as T^-3/2 (undamped modes, white noise), and the pair is
resolved once its separation is ``RESOLUTION`` of its combined standard errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from msic.plant import modal_fit
from msic.plant.record import BAND_FRACTION, Record, decimate, scaled_std
from msic.types import FloatArray

__all__ = ["Coarse", "RESOLUTION", "SPLITS", "State", "coarse_copy", "grow", "needed_duration",
           "pencil_poles", "significant_fit"]

SPLITS = (0.2, 0.5, 1.0)
"""Starting separations of a split mode, in FFT bins 2 pi / T."""
RESOLUTION = 4.0
"""A pair is resolved when its separation is this many combined standard errors."""
MAX_GROW = 3
"""Most modes the order step adds to what the pencil found."""
CANDIDATES = 2
"""The strongest in-band modes tried for a split."""
TRIAL_TOL = 1e-6
"""The solver's tolerances for the split starts (the best one is then polished)."""


def pencil_poles(record: Record, hi: float, order: int | None) -> modal_fit.Poles:
    """The pencil's poles of a record of any length, from copies spanning all of it.

    A record within ``PENCIL_SAMPLES`` is used as it is.  A longer one is
    decimated by the smallest factor q that brings it within them; when ``hi``
    lies above BAND_FRACTION of that copy's Nyquist frequency, the poles above
    it come from a second pencil on the leading ``PENCIL_SAMPLES`` samples at
    the full rate (a shorter span, but those modes are many cycles long).

    Parameters
    ----------
    record : Record
    hi : float
        Highest frequency of interest, rad/s.
    order : int or None
        Smallest model order of each pencil.

    Returns
    -------
    Poles
        The order reported is the largest used.
    """
    q = math.ceil(record.n / modal_fit.PENCIL_SAMPLES)
    parts = []
    if q > 1:
        low = decimate(record, q).record
        band = BAND_FRACTION * np.pi / low.dt
        parts.append((low, 0.0, band if hi > band else math.inf))
    if q == 1 or hi > parts[0][2]:
        parts.append((record, parts[0][2] if parts else 0.0, math.inf))
    lam, orders, capped = [], [], False
    for rec, w_lo, w_hi in parts:
        y = rec.signals / scaled_std(rec.signals)[:, None]
        p = modal_fit.pencil(y - y.mean(axis=1, keepdims=True), rec.dt, order)
        lam.append(p.lam[(np.abs(p.lam.imag) >= w_lo) & (np.abs(p.lam.imag) < w_hi)])
        orders.append(p.order)
        capped |= p.capped
    return modal_fit.Poles(np.concatenate(lam), max(orders), capped)


@dataclass(frozen=True)
class State:
    """A fit with its modes: sigma, w_d, the linear part, per-mode strength and verdict."""

    fit: modal_fit.Fit
    sig: FloatArray
    wd: FloatArray
    lin: FloatArray
    """(signals, 1 + 2K): offset, then (a, b) per mode."""
    strength: FloatArray
    bad: FloatArray
    """True where a mode is insignificant or not a mode (over-damped, w_d <= 0)."""

    @property
    def K(self) -> int:
        return int(self.sig.size)

    @property
    def wn(self) -> FloatArray:
        return np.hypot(self.sig, self.wd)

    @property
    def rss(self) -> float:
        return float(np.sum(self.fit.residual ** 2))


def _state(t: FloatArray, y: FloatArray, sig: FloatArray, wd: FloatArray,
           max_zeta: float, tol: float = 1e-12) -> State:
    res = modal_fit.fit(t, y, sig, wd, tol)
    K = sig.size
    x = res.x
    sig, wd = x[:K], x[K:2 * K]
    lin = x[2 * K:].reshape(y.shape[0], 1 + 2 * K)
    amp = np.hypot(lin[:, 1::2], lin[:, 2::2])
    strength = np.sqrt(np.sum(amp ** 2, axis=0))
    with np.errstate(invalid="ignore", divide="ignore"):
        weak = strength < modal_fit.SIGNIFICANCE * modal_fit.amp_std(res.cov, lin, K, y.shape[0])
        bad = weak | _not_mode(sig, wd, max_zeta)
    return State(res, sig, wd, lin, strength, bad)


def _not_mode(sig: FloatArray, wd: FloatArray, max_zeta: float) -> FloatArray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return ~(sig / np.hypot(sig, wd) < max_zeta) | ~(wd > 0)


def _bic_gain(fewer: State, more: State, n_total: int, n_sig: int) -> float:
    """How far the BIC prefers ``more`` (one mode more): > 0 if it does."""
    if not (more.rss > 0 and fewer.rss > 0):
        return -math.inf
    return n_total * math.log(fewer.rss / more.rss) - (2 + 2 * n_sig) * math.log(n_total)


def significant_fit(t: FloatArray, y: FloatArray, sig: FloatArray, wd: FloatArray,
                    max_zeta: float) -> State:
    """Fit, then drop insignificant modes one at a time (the weakest first), refitting.

    A mode whose amplitude is below ``SIGNIFICANCE`` standard errors is dropped
    only if the fit without it is preferred by the BIC: the amplitudes of two
    close modes are strongly correlated, so each can look insignificant alone
    while the pair is not.  Poles that are not modes (over-damped, w_d <= 0)
    are dropped outright.

    Parameters
    ----------
    t : ndarray
        Sample times, s.
    y : ndarray
        Signals, (S, n).
    sig, wd : ndarray
        Starting poles: decay rates (1/s), damped frequencies (rad/s).
    max_zeta : float
        Poles damped more than this are not modes.

    Returns
    -------
    State
        Its ``bad`` marks the modes still not significant (all, if none is).
    """
    S, n = y.shape
    st = _state(t, y, sig, wd, max_zeta)
    kept = np.zeros(st.K, dtype=bool)
    while st.K > 1:
        flagged = np.flatnonzero(st.bad & ~kept)
        if flagged.size == 0:
            break
        notmode = _not_mode(st.sig, st.wd, max_zeta)
        pick = flagged[notmode[flagged]] if notmode[flagged].any() else flagged
        worst = pick[np.argmin(st.strength[pick])]
        without = _state(t, y, np.delete(st.sig, worst), np.delete(st.wd, worst), max_zeta)
        if not notmode[worst] and _bic_gain(without, st, S * n, S) > 0:
            kept[worst] = True
            continue
        st, kept = without, np.delete(kept, worst)
    bad = st.bad & ~kept | _not_mode(st.sig, st.wd, max_zeta)
    return State(st.fit, st.sig, st.wd, st.lin, st.strength, bad)


@dataclass(frozen=True)
class Coarse:
    """The record decimated to at most ``PENCIL_SAMPLES``: times from the record's start,
    signals scaled to unit std, and the band it holds (rad/s)."""

    t: FloatArray
    y: FloatArray
    band: float


def coarse_copy(record: Record) -> Coarse | None:
    """The whole record decimated to at most ``PENCIL_SAMPLES`` (None if it is no longer).

    Parameters
    ----------
    record : Record

    Returns
    -------
    Coarse or None
    """
    q = math.ceil(record.n / modal_fit.PENCIL_SAMPLES)
    if q <= 1:
        return None
    low = decimate(record, q).record
    return Coarse(low.t - record.t[0], low.signals / scaled_std(low.signals)[:, None],
                  BAND_FRACTION * np.pi / low.dt)


def _trial(t: FloatArray, y: FloatArray, sig: FloatArray,
           wd: FloatArray) -> tuple[float, FloatArray, FloatArray] | None:
    try:
        f = modal_fit.fit(t, y, sig, wd, TRIAL_TOL)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(f.residual)):
        return None
    K = sig.size
    return float(np.sum(f.residual ** 2)), f.x[:K], f.x[K:2 * K]


def _splits(t: FloatArray, y: FloatArray, st: State, lo: float, hi: float,
            max_zeta: float, coarse: Coarse | None) -> State | None:
    """The best (least RSS) K + 1 mode fit over the split starts, or None.

    A split of a mode inside the coarse copy's band is tried there (its modes
    in that band only: the same information, a fraction of the samples); the
    best start of each kind is then polished on the full data.
    """
    inband = np.flatnonzero(~st.bad & (st.wn >= lo) & (st.wn <= hi))
    inband = inband[np.argsort(-st.strength[inband])][:CANDIDATES]
    bin_w = 2 * np.pi / (t[-1] - t[0])
    best: dict[bool, tuple[float, FloatArray, FloatArray]] = {}
    for i in inband:
        on_coarse = coarse is not None and st.wn[i] < coarse.band
        for frac in SPLITS:
            d = 0.5 * frac * bin_w
            if st.wd[i] - d <= 0:
                continue
            sig = np.concatenate((st.sig, [st.sig[i]]))
            wd = np.concatenate((st.wd, [st.wd[i] + d]))
            wd[i] -= d
            if on_coarse:
                assert coarse is not None
                sub = np.hypot(sig, wd) < coarse.band
                r = _trial(coarse.t, coarse.y, sig[sub], wd[sub])
                if r is not None:
                    sig[sub], wd[sub] = r[1], r[2]
            else:
                r = _trial(t, y, sig, wd)
                if r is not None:
                    sig, wd = r[1], r[2]
            if r is not None and (on_coarse not in best or r[0] < best[on_coarse][0]):
                best[on_coarse] = (r[0], sig, wd)
    # the winners polished to full precision on the full data
    out: State | None = None
    for _, sig, wd in best.values():
        try:
            cand = _state(t, y, sig, wd, max_zeta)
        except (np.linalg.LinAlgError, ValueError):
            continue
        if np.all(np.isfinite(cand.fit.residual)) and (out is None or cand.rss < out.rss):
            out = cand
    return out


def _prefers(st: State, cand: State, n_total: int, n_sig: int) -> bool:
    """The BIC prefers ``cand`` (one mode more), and all its poles are modes."""
    if _not_mode(cand.sig, cand.wd, math.inf).any():
        return False
    return _bic_gain(st, cand, n_total, n_sig) > 0


def grow(t: FloatArray, y: FloatArray, st: State, lo: float, hi: float,
         max_zeta: float, coarse: Coarse | None = None) -> tuple[State, State | None]:
    """Add modes by splitting in-band ones while the information criterion prefers it.

    Parameters
    ----------
    t : ndarray
        Sample times, s.
    y : ndarray
        Signals, (S, n).
    st : State
        The significant fit to start from.
    lo, hi : float
        Band of interest, rad/s: only modes there are split.
    max_zeta : float
        Poles damped more than this are not modes.
    coarse : Coarse, optional
        The record decimated (:func:`coarse_copy`), for the trial starts.

    Returns
    -------
    (State, State or None)
        The fit kept, and the best split it rejected (None if none was fitted).
    """
    S, n = y.shape
    rejected: State | None = None
    for _ in range(MAX_GROW):
        cand = _splits(t, y, st, lo, hi, max_zeta, coarse)
        if cand is None or not _prefers(st, cand, S * n, S):
            rejected = cand
            break
        st = cand
    return st, rejected


def needed_duration(duration: float, rejected: State | None, lo: float,
                    hi: float) -> float | None:
    """Record length (s) at which the closest in-band pair of the rejected split resolves.

    The standard errors of the pair's frequencies scale as T^-3/2; the pair
    is resolved when its separation is ``RESOLUTION`` x sqrt(s_a^2 + s_b^2).

    Parameters
    ----------
    duration : float
        The record's length, s.
    rejected : State or None
        The best split :func:`grow` rejected.
    lo, hi : float
        Band of interest, rad/s.

    Returns
    -------
    float or None
        None when there is no pair to judge from.
    """
    if rejected is None:
        return None
    wn = rejected.wn
    K = rejected.K
    idx = np.flatnonzero((wn >= lo) & (wn <= hi) & (rejected.wd > 0))
    if idx.size < 2:
        return None
    idx = idx[np.argsort(wn[idx])]
    gaps = np.diff(wn[idx])
    j = int(np.argmin(gaps))
    a, b = idx[j], idx[j + 1]
    cov = rejected.fit.cov
    var = 0.0
    for i in (a, b):
        g = np.array([rejected.sig[i], rejected.wd[i]]) / wn[i]
        c2 = cov[np.ix_([i, K + i], [i, K + i])]
        var += max(float(g @ c2 @ g), 0.0)
    if not (gaps[j] > 0 and var > 0 and math.isfinite(var)):
        return None
    return duration * max(RESOLUTION * math.sqrt(var) / gaps[j], 1.0) ** (2.0 / 3.0)
