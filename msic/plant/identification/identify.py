"""Modal frequencies and damping from a free-response record (the paper's section 4.2).

The paper disturbs the plant, records eta(W/2, t) at 0.01 s and reads the
resonances off an FFT, whose bin spacing on a T-second record is 2 pi / T
(1.57 rad/s for 4 s): the swing (4.7 rad/s) and the first sloshing mode
(6.3 rad/s) are barely two bins apart.  Here the record is fitted instead by a
sum of damped sinusoids, which resolves modes far closer than a bin when the
noise allows:

1. matrix pencil (Hua & Sarkar 1990; with stacked Hankel matrices for several
   signals, which share the poles) on a copy decimated to span the whole
   record: the signal subspace's shift invariance gives the discrete poles
   z_k = exp(lambda_k dt) in one eigenproblem, the model order from the
   singular values above the noise floor;
2. nonlinear least squares (``scipy.optimize.least_squares``) of all signals
   at once, y_s(t) = c_s + sum_k exp(-sigma_k t) (a_sk cos w_dk t + b_sk sin w_dk t),
   from the pencil's poles, by variable projection (the linear parameters
   solved inside); a mode whose amplitude is not significant (< 3 standard
   errors) is dropped and the fit repeated, unless the Bayesian information
   criterion prefers the fit with it (two close modes: each amplitude alone
   looks insignificant, the pair is not);
3. the model order: every in-band mode split in two at several separations
   (a multi-start, a fraction of an FFT bin to one bin), refitted, and the
   best K + 1 mode fit kept when the BIC prefers it; so a pair the pencil saw
   as one pole is resolved as far as the noise allows (close to the
   Cramer-Rao bound in the seeded battery, ``tests/test_identify_battery.py``);
4. uncertainty: the fit's covariance s^2 (J^T J)^-1 (white noise, correct
   model order), carried to w_n = |lambda| and zeta = sigma / w_n: the 1-sigma
   ``freqs_std`` / ``zeta_std``.  ``freqs_u90`` / ``zeta_u90`` are the
   half-widths of 90 % intervals, ``U90`` = 3 standard errors: the Gaussian
   1.645 inflated by 1.8 for what the linearized covariance leaves out (weak
   modes the record holds but the fit cannot afford, the nonlinearity near
   the resolution limit), so that w +- u90 held the truth in >= 90 % of the
   battery's trials for every mode carrying >= 5 % of a record's rms (50
   seeds, 5 % noise, 4 s).  Not for a pair the record cannot resolve (its
   Cramer-Rao bound above about a third of the separation): that is reported
   as one mode, between the two, and its interval covers neither.

With ``n_modes`` asked and fewer found, the error says how close a pair the
record resolves at its noise and names the record length closer ones need
(:func:`msic.plant.identification.modal_resolution.resolution`).

The steps live in :mod:`msic.plant.identification.modal_fit`,
:mod:`msic.plant.identification.modal_order` and
:mod:`msic.plant.identification.modal_resolution`;
records, and the decimation that keeps a long record's cost bounded, in
:mod:`msic.plant.identification.record`.

A Hann-windowed, zero-padded FFT with parabolic peak interpolation is reported
beside it as a cross-check, with its bin spacing, so the resolution claimed is
visible next to what a plain spectrum would give.

The JSON (:meth:`Identification.to_json`) has ``freqs`` (rad/s) and ``zeta``
(one per frequency): what ``msic design --from FILE`` reads; beside them
``freqs_std``, ``zeta_std`` (1-sigma) and ``freqs_u90``, ``zeta_u90`` (90 %).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from msic.errors import DesignError
from msic.plant.identification import modal_fit, modal_order, modal_resolution
from msic.plant.identification.record import (
    FIT_SAMPLES,
    Record,
    band_limit,
    decimate,
    filter_gain,
    free_response_record,
    make_record,
    read_record,
    scaled_std,
)
from msic.types import FloatArray

__all__ = ["FftPeaks", "Identification", "Record", "U90", "fft_peaks", "free_response_record",
           "identify", "make_record", "read_record"]

U90 = 3.0
"""Half-width of the reported 90 % interval, in standard errors (see the module docstring)."""


@dataclass(frozen=True)
class FftPeaks:
    """Windowed-FFT peaks (rad/s, interpolated) and the plain FFT's bin spacing."""

    freqs: FloatArray
    bin_spacing: float


def fft_peaks(record: Record, fmin: float, fmax: float, rel_height: float = 0.05,
              pad: int = 16) -> FftPeaks:
    """Hann window, zero-padding x``pad``, parabolic interpolation of the log magnitude.

    Parameters
    ----------
    record : Record
    fmin, fmax : float
        Band searched, rad/s.
    rel_height : float
        Peaks below this fraction of the highest are dropped.
    pad : int
        Zero-padding factor.

    Returns
    -------
    FftPeaks
    """
    y = record.signals / np.max(np.abs(record.signals), axis=1, keepdims=True)
    y = y - y.mean(axis=1, keepdims=True)
    y = y / np.std(y, axis=1, keepdims=True)
    nfft = pad * record.n
    spec = np.sum(np.abs(np.fft.rfft(y * np.hanning(record.n), nfft, axis=1)) ** 2, axis=0)
    w = 2 * np.pi * np.fft.rfftfreq(nfft, record.dt)
    logm = np.log(spec + 1e-300)
    i = np.arange(1, spec.size - 1)
    pk = i[(spec[i] > spec[i - 1]) & (spec[i] >= spec[i + 1]) & (spec[i] > rel_height * spec.max())
           & (w[i] >= fmin) & (w[i] <= fmax)]
    a, b, c = logm[pk - 1], logm[pk], logm[pk + 1]
    den = a - 2 * b + c
    off = np.where(den != 0, 0.5 * (a - c) / np.where(den != 0, den, 1.0), 0.0)
    return FftPeaks(w[pk] + off * (w[1] - w[0]), 2 * np.pi / record.duration)


@dataclass(frozen=True)
class Identification:
    """Identified modes, ascending in frequency, with 1-sigma uncertainties."""

    freqs: FloatArray
    zetas: FloatArray
    freqs_std: FloatArray
    zetas_std: FloatArray
    amplitudes: FloatArray
    """(signals, modes): initial amplitude sqrt(a^2 + b^2) in each signal's units."""
    signals: tuple[str, ...]
    order: int
    residual_rms: FloatArray
    """Per signal, the fit's residual rms (the noise estimate)."""
    fft: FftPeaks
    fmin: float
    fmax: float
    duration: float
    dt: float
    n: int
    decimation: int = 1
    """The factor the record was decimated by before the fit (1: used as it is)."""
    fit_samples: int = 0
    """Samples per signal the fit used."""
    warnings: tuple[str, ...] = field(default_factory=tuple)

    def to_json(self) -> dict[str, Any]:
        """Plain JSON types; an uncertainty the fit could not estimate is null, never NaN."""
        return {
            "freqs": self.freqs.tolist(),
            "zeta": self.zetas.tolist(),
            "freqs_std": _finite(self.freqs_std),
            "zeta_std": _finite(self.zetas_std),
            "freqs_u90": _finite(U90 * self.freqs_std),
            "zeta_u90": _finite(U90 * self.zetas_std),
            "freqs_hz": (self.freqs / (2 * np.pi)).tolist(),
            "amplitudes": {s: a.tolist() for s, a in zip(self.signals, self.amplitudes,
                                                         strict=True)},
            "residual_rms": dict(zip(self.signals, self.residual_rms.tolist(), strict=True)),
            "method": "matrix pencil + nonlinear least squares on damped sinusoids",
            "resolution": {
                "fft_bin_rad_s": self.fft.bin_spacing,
                "hann_mainlobe_halfwidth_rad_s": 2 * self.fft.bin_spacing,
                "fit_freq_1sigma_rad_s": (float(np.max(self.freqs_std))
                                          if self.freqs.size else None),
                "closest_pair_rad_s": (float(np.min(np.diff(self.freqs)))
                                       if self.freqs.size > 1 else None),
                "note": "1-sigma from the fit's covariance (white noise, right model order); "
                        f"the 90 % intervals are {U90:g} of them (calibrated on seeded trials)",
            },
            "fft_peaks": self.fft.freqs.tolist(),
            "range_rad_s": [self.fmin, self.fmax],
            "record": {"n": self.n, "dt": self.dt, "duration": self.duration,
                       "signals": list(self.signals), "decimation": self.decimation,
                       "fit_samples": self.fit_samples},
            "warnings": list(self.warnings),
        }


def _finite(a: FloatArray) -> list[float | None]:
    return [float(x) if math.isfinite(x) else None for x in a]


def _check_range(record: Record, fmin: float | None, fmax: float | None) -> tuple[float, float]:
    nyq = np.pi / record.dt
    limit = band_limit(record)
    lo = 2 * np.pi / record.duration if fmin is None else float(fmin)
    hi = limit if fmax is None else float(fmax)
    if not (math.isfinite(lo) and lo > 0):
        raise DesignError("fmin", lo, "a positive frequency in rad/s")
    if not (math.isfinite(hi) and hi > 0):
        raise DesignError("fmax", hi, "a positive frequency in rad/s")
    if hi >= nyq:
        raise DesignError("fmax", hi, f"below the record's Nyquist frequency pi/dt = "
                          f"{nyq:.4g} rad/s", "sample faster")
    if hi > limit * (1 + 1e-12):
        raise DesignError("fmax", hi, f"at most {limit:.6g} rad/s for a record of {record.n} "
                          f"samples: the fit uses at most {FIT_SAMPLES} per signal, so this "
                          "one is decimated to that", "lower fmax or use a shorter record")
    if lo >= hi:
        raise DesignError("fmin", lo, f"below fmax={hi:.4g} rad/s")
    need = 2 * np.pi / lo
    if record.duration < need * (1 - 1e-9):
        raise DesignError("record", f"{record.duration:.4g} s",
                          f"at least one period of fmin={lo:.4g} rad/s, {need:.4g} s",
                          "record longer or raise fmin")
    return lo, hi


def _too_few(duration: float, found: int, asked: int,
             res: modal_resolution.Resolution | None) -> DesignError:
    what = (f"long enough to resolve {asked} modes (the fit finds {found} significant in "
            "range)")
    if res is None:
        return DesignError("record", f"{duration:.4g} s", what,
                           "record longer or cleaner, or lower the damping")
    need = ", ".join(f"{sep:.0%} apart " + ("need about " if j == 0 else "")
                     + (f"{T:.3g} s" if T is not None else
                        f"more than {modal_resolution.MAX_LENGTH * duration:.3g} s")
                     for j, (sep, T) in enumerate(res.lengths))
    close = (f"two modes down to about {res.separation:.1%} apart"
             if res.separation < modal_resolution.MAX_SEPARATION * 0.999
             else f"no pair closer than {modal_resolution.MAX_SEPARATION:.0%} apart")
    return DesignError("record", f"{duration:.4g} s",
                       f"{what}: at this noise it resolves {close}; two modes {need}",
                       "record longer or cleaner")


def identify(record: Record, n_modes: int | None = None, fmin: float | None = None,
             fmax: float | None = None, max_zeta: float = 0.5) -> Identification:
    """Natural frequencies (rad/s), damping ratios and their 1-sigma errors.

    ``n_modes``: report exactly this many (the strongest significant ones),
    else every significant mode in [fmin, fmax] (default: one period in the
    record .. 0.8 x Nyquist of the record as the fit uses it: one longer than
    ``FIT_SAMPLES`` samples is decimated, see :mod:`msic.plant.identification.record`).  Memory
    and time are bounded by ``FIT_SAMPLES``, ``modal_fit.PENCIL_SAMPLES`` and
    ``modal_fit.MAX_ORDER`` whatever the record's length.

    Parameters
    ----------
    record : Record
        The free response (time, signals).
    n_modes : int, optional
        Modes to report.
    fmin, fmax : float, optional
        Band of interest, rad/s.
    max_zeta : float
        Poles damped more than this are not modes.

    Returns
    -------
    Identification
        As JSON (``to_json``): what ``msic design --from`` reads.

    Raises
    ------
    DesignError
        A band the record cannot serve, or no significant mode; fewer than
        ``n_modes`` resolved: parameter ``record``, with the lengths closer
        pairs need at this noise.
    """
    lo, hi = _check_range(record, fmin, fmax)
    if n_modes is not None and (isinstance(n_modes, bool) or not isinstance(n_modes, int)
                                or n_modes < 1):
        raise DesignError("modes", n_modes, "a positive integer number of modes")
    if n_modes is not None and record.n < 8 * n_modes + 8:
        raise DesignError("record", f"{record.n} samples",
                          f"at least {8 * n_modes + 8} samples for {n_modes} modes")
    dec = decimate(record)
    used = dec.record
    t = used.t - record.t[0]
    dt = used.dt
    scale = scaled_std(used.signals)
    y = used.signals / scale[:, None]
    coarse = modal_order.coarse_copy(record)
    poles = modal_order.pencil_poles(record, hi, None if n_modes is None else 2 * n_modes + 2,
                                     coarse)
    lam = poles.lam
    warnings = []
    if poles.capped:
        warnings.append(f"the record needs more than {modal_fit.MAX_ORDER} poles: it is not "
                        "a free response of a few modes (a forced part, a ramp, steps?); "
                        "choose the free part with --t-start and the signals with --signal")
    wn = np.abs(lam)
    zeta = -lam.real / np.where(wn > 0, wn, 1.0)
    # every oscillating pole is kept in the fit, in range or not: a mode left out
    # of the model would bias the others; only the reported ones must be in range
    keep = (lam.imag > 0) & (wn >= 0.25 * lo) & (lam.imag < np.pi / dt) \
        & (zeta < max_zeta) & (zeta > -0.2)
    sig, wd = modal_fit.screen(t, y, -lam.real[keep], lam.imag[keep])
    if not np.any((np.hypot(sig, wd) >= lo) & (np.hypot(sig, wd) <= hi)):
        raise DesignError("record", "no oscillation found",
                          f"a free response with modes between {lo:.4g} and {hi:.4g} rad/s",
                          "the record may be noise at this length: record longer or cleaner")
    st = modal_order.significant_fit(t, y, sig, wd, max_zeta)
    if not poles.capped:        # a forced record: no order step on what is not a free response
        st = modal_order.grow(t, y, st, lo, hi, max_zeta, coarse)
    sig, wd, bad, strength, lin = st.sig, st.wd, st.bad, st.strength, st.lin
    cov, resid, K = st.fit.cov, st.fit.residual, st.K
    amp = np.hypot(lin[:, 1::2], lin[:, 2::2])
    wn = st.wn
    zeta = sig / wn
    idx = np.flatnonzero(~bad & (wn >= lo) & (wn <= hi))
    if idx.size == 0:
        raise DesignError("record", "no significant mode",
                          f"a free response with modes between {lo:.4g} and {hi:.4g} rad/s",
                          "the record may be noise at this length: record longer or cleaner")
    if n_modes is not None:
        if idx.size < n_modes:
            raise _too_few(record.duration, idx.size, n_modes,
                           modal_resolution.resolution(t, y, st, lo, hi))
        idx = idx[np.argsort(-strength[idx])[:n_modes]]
    idx = idx[np.argsort(wn[idx])]
    # (w_n, zeta) from (sigma, w_d): the delta method on the fit's covariance
    f_std, z_std = np.empty(idx.size), np.empty(idx.size)
    for j, i in enumerate(idx):
        c2 = cov[np.ix_([i, K + i], [i, K + i])]
        gw = np.array([sig[i], wd[i]]) / wn[i]
        gz = np.array([wd[i] ** 2, -sig[i] * wd[i]]) / wn[i] ** 3
        f_std[j] = math.sqrt(max(float(gw @ c2 @ gw), 0.0))
        z_std[j] = math.sqrt(max(float(gz @ c2 @ gz), 0.0))
    # amplitudes as the record holds them: undo the decimating filter's gain at each pole
    gain = np.abs(filter_gain(dec.taps, -sig[idx] + 1j * wd[idx], record.dt))
    return Identification(
        freqs=wn[idx], zetas=zeta[idx], freqs_std=f_std, zetas_std=z_std,
        amplitudes=amp[:, idx] / gain * scale[:, None], signals=record.names,
        order=poles.order, residual_rms=np.sqrt(np.mean(resid**2, axis=1)) * scale,
        fft=fft_peaks(used, lo, hi), fmin=lo, fmax=hi, duration=record.duration,
        dt=record.dt, n=record.n, decimation=dec.factor, fit_samples=used.n,
        warnings=tuple(warnings))
