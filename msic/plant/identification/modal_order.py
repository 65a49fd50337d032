"""The model order of a modal fit: which modes a record holds, close pairs included.

The matrix pencil (:func:`msic.plant.identification.modal_fit.pencil`) gives the starting
poles, but two modes closer than about one FFT bin (2 pi / T) on a noisy
record often come out of it as one pole, and a fit started there stays with
one mode between them.  So:

1. :func:`pencil_poles`: the pencil sees the whole record, decimated by the
   record's anti-alias FIR to at most ``PENCIL_SAMPLES`` (:func:`coarse_copy`),
   not only its leading samples (those still give poles above that band);
2. :func:`significant_fit`: insignificant modes dropped one at a time;
3. :func:`grow`: each in-band mode split in two at +-delta/2 for several delta
   (a multi-start, tried on the coarse copy, the best polished on the full
   data); the K + 1 mode fit is kept when the Bayesian information criterion
   prefers it, S N ln(RSS_K / RSS_K+1) > (2 + 2 S) ln(S N) (S signals of N
   samples, 2 + 2 S parameters a mode); repeated while it does.

When fewer modes are found than asked, :mod:`msic.plant.identification.modal_resolution`
says how close a pair the record resolves and sizes one for closer pairs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from msic.plant.identification import modal_fit
from msic.plant.identification.record import BAND_FRACTION, Record, decimate, scaled_std
from msic.types import FloatArray

__all__ = ["Coarse", "SPLITS", "State", "coarse_copy", "grow", "pencil_poles", "significant_fit"]

SPLITS = (0.2, 0.5, 1.0)
"""Starting separations of a split mode, in FFT bins 2 pi / T."""
RSS_FLOOR = 1e-9
"""Residual rms, relative to the signals' std, below which a fit is exact."""
MAX_GROW, CANDIDATES = 3, 2
"""Most modes the order step adds; the strongest in-band modes tried for a split."""
TRIAL_TOL = 1e-6
"""The solver's tolerances for the split starts (the best one is then polished)."""


@dataclass(frozen=True)
class Coarse:
    """The record decimated: times from its start, signals at unit std, the band (rad/s)."""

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


def pencil_poles(record: Record, hi: float, order: int | None,
                 coarse: Coarse | None) -> modal_fit.Poles:
    """The pencil's poles of a record of any length, from copies spanning all of it.

    A record within ``PENCIL_SAMPLES`` is used as it is, a longer one through
    its :func:`coarse_copy`; when ``hi`` lies above that copy's band, the
    poles above it come from a second pencil on the leading
    ``PENCIL_SAMPLES`` samples at the full rate (a shorter span, but those
    modes are many cycles long).

    Parameters
    ----------
    record : Record
    hi : float
        Highest frequency of interest, rad/s.
    order : int or None
        Smallest model order of each pencil.
    coarse : Coarse or None
        The record decimated, from :func:`coarse_copy`.

    Returns
    -------
    Poles
        The order reported is the largest used.
    """
    parts = []
    if coarse is not None:
        parts.append((coarse.y, float(coarse.t[1] - coarse.t[0]), 0.0,
                      coarse.band if hi > coarse.band else math.inf))
    if coarse is None or hi > coarse.band:
        parts.append((record.signals / scaled_std(record.signals)[:, None], record.dt,
                      parts[0][3] if parts else 0.0, math.inf))
    lam, orders, capped = [], [], False
    for y, dt, w_lo, w_hi in parts:
        p = modal_fit.pencil(y - y.mean(axis=1, keepdims=True), dt, order)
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
    """How far the BIC prefers ``more`` (one mode more): > 0 if it does.

    Residuals below ``RSS_FLOOR`` of the (unit-std) signals per sample are
    rounding, not noise: a noiseless record gains nothing from another mode.
    """
    floor = n_total * RSS_FLOOR**2
    if not (math.isfinite(more.rss) and math.isfinite(fewer.rss)):
        return -math.inf
    return (n_total * math.log(max(fewer.rss, floor) / max(more.rss, floor))
            - (2 + 2 * n_sig) * math.log(n_total))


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
    best: dict[bool, tuple[float, FloatArray, FloatArray, int]] = {}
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
                best[on_coarse] = (r[0], sig, wd, int(i))
    # the winners polished to full precision on the full data
    out: State | None = None
    for _, sig, wd, i in best.values():
        try:
            cand = _state(t, y, sig, wd, max_zeta)
        except (np.linalg.LinAlgError, ValueError):
            continue
        if np.all(np.isfinite(cand.fit.residual)) and (out is None or cand.rss < out.rss):
            # the pair is judged by the information criterion, not by each amplitude
            pair = [i, cand.K - 1]
            bad = cand.bad.copy()
            bad[pair] = _not_mode(cand.sig[pair], cand.wd[pair], max_zeta)
            out = State(cand.fit, cand.sig, cand.wd, cand.lin, cand.strength, bad)
    return out


def _prefers(st: State, cand: State, n_total: int, n_sig: int) -> bool:
    """The BIC prefers ``cand`` (one mode more), and all its poles are modes."""
    if _not_mode(cand.sig, cand.wd, math.inf).any():
        return False
    return _bic_gain(st, cand, n_total, n_sig) > 0


def grow(t: FloatArray, y: FloatArray, st: State, lo: float, hi: float,
         max_zeta: float, coarse: Coarse | None = None) -> State:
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
    State
        The fit kept.
    """
    S, n = y.shape
    for _ in range(MAX_GROW):
        cand = _splits(t, y, st, lo, hi, max_zeta, coarse)
        if cand is None or not _prefers(st, cand, S * n, S):
            break
        st = cand
    return st
