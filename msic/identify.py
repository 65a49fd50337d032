"""Modal frequencies and damping from a free-response record (the paper's section 4.2).

The paper disturbs the plant, records eta(W/2, t) at 0.01 s and reads the
resonances off an FFT, whose bin spacing on a T-second record is 2 pi / T
(1.57 rad/s for 4 s): the swing (4.7 rad/s) and the first sloshing mode
(6.3 rad/s) are barely two bins apart.  Here the record is fitted instead by a
sum of damped sinusoids, which resolves modes far closer than a bin when the
noise allows:

1. matrix pencil (Hua & Sarkar 1990; with stacked Hankel matrices for several
   signals, which share the poles): the signal subspace's shift invariance
   gives the discrete poles z_k = exp(lambda_k dt) in one eigenproblem, the
   model order from the singular values above the noise floor;
2. nonlinear least squares (``scipy.optimize.least_squares``) of all signals
   at once, y_s(t) = c_s + sum_k exp(-sigma_k t) (a_sk cos w_dk t + b_sk sin w_dk t),
   from the pencil's poles; modes whose amplitude is not significant (< 3
   standard errors) are dropped and the fit repeated;
3. uncertainty: the fit's covariance s^2 (J^T J)^-1 (white noise, correct
   model order), carried to w_n = |lambda| and zeta = sigma / w_n.

A Hann-windowed, zero-padded FFT with parabolic peak interpolation is reported
beside it as a cross-check, with its bin spacing, so the resolution claimed is
visible next to what a plain spectrum would give.

The JSON (:meth:`Identification.to_json`) has ``freqs`` (rad/s) and ``zeta``
(one per frequency): what ``msic design --from FILE`` reads.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from msic.errors import DesignError

FloatArray = NDArray[np.float64]

MIN_SAMPLES = 16
UNIFORM_TOL = 1e-3
"""Largest deviation of a sample interval from the mean, as a fraction of it."""
SIGNIFICANCE = 3.0
MAX_ORDER = 60


@dataclass(frozen=True)
class Record:
    """A uniformly sampled record: times (s) and signals (rows)."""

    t: FloatArray
    signals: FloatArray
    names: tuple[str, ...]

    @property
    def n(self) -> int:
        return int(self.t.size)

    @property
    def dt(self) -> float:
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def select(self, names: Sequence[str]) -> Record:
        """Only the named signals."""
        idx = []
        for nm in names:
            if nm not in self.names:
                raise DesignError("signal", nm, "one of the record's columns: "
                                  + ", ".join(self.names))
            idx.append(self.names.index(nm))
        return Record(self.t, self.signals[idx], tuple(names))


def make_record(t: ArrayLike, signals: ArrayLike, names: Sequence[str] | None = None) -> Record:
    """A validated record: at least 16 samples, strictly increasing, uniformly sampled."""
    tt = np.asarray(t, dtype=float)
    ys = np.atleast_2d(np.asarray(signals, dtype=float))
    if tt.ndim != 1 or tt.size == 0:
        raise DesignError("record", "empty", "a time column with samples")
    if ys.shape[1] != tt.size:
        raise DesignError("record", f"{ys.shape[1]} signal samples / {tt.size} times",
                          "one value per time in every signal")
    if ys.shape[0] == 0:
        raise DesignError("record", "no signals", "a time column and at least one signal")
    if tt.size < MIN_SAMPLES:
        raise DesignError("record", f"{tt.size} samples", f"at least {MIN_SAMPLES} samples")
    if not (np.all(np.isfinite(tt)) and np.all(np.isfinite(ys))):
        raise DesignError("record", "non-finite value", "finite times and signal values")
    d = np.diff(tt)
    if np.any(d <= 0):
        i = int(np.flatnonzero(d <= 0)[0])
        raise DesignError("record.t", f"t[{i + 1}]={tt[i + 1]:.6g} after {tt[i]:.6g}",
                          "strictly increasing times")
    dt = (tt[-1] - tt[0]) / (tt.size - 1)
    if np.max(np.abs(d - dt)) > UNIFORM_TOL * dt:
        raise DesignError("record.t", f"intervals {d.min():.6g}..{d.max():.6g} s",
                          "uniform sampling", "resample the record onto a uniform grid")
    flat = [i for i in range(ys.shape[0]) if np.ptp(ys[i]) == 0]
    nm = tuple(names) if names is not None else tuple(f"y{i + 1}" for i in range(ys.shape[0]))
    if len(nm) != ys.shape[0]:
        raise DesignError("record", f"{len(nm)} names / {ys.shape[0]} signals", "one name each")
    if flat:
        raise DesignError("signal", nm[flat[0]], "a signal that varies (this one is constant)")
    return Record(tt, ys, nm)


def read_record(path: str | Path) -> Record:
    """A CSV: first column time (s), then one or more signals; an optional header row.

    Lines starting with '#' are comments.  Columns are named from the header
    (else y1, y2, ...).
    """
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    except OSError as exc:
        raise DesignError("record", str(path), f"a readable CSV file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise DesignError("record", str(path), "a text CSV file") from None
    rows = [[c.strip() for c in r] for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise DesignError("record", str(path), "a CSV with a time column and samples (it is empty)")
    header: list[str] | None = None
    if not _numeric(rows[0]):
        header, rows = rows[0], rows[1:]
    if not rows:
        raise DesignError("record", str(path), "samples below the header (none found)")
    width = len(rows[0])
    if width < 2:
        raise DesignError("record", str(path), "a time column and at least one signal column")
    data = np.empty((len(rows), width))
    for i, r in enumerate(rows):
        if len(r) != width:
            raise DesignError("record", f"line with {len(r)} fields",
                              f"{width} fields on every line (data row {i + 1})")
        try:
            data[i] = [float(c) for c in r]
        except ValueError:
            raise DesignError("record", f"data row {i + 1}: {','.join(r)}",
                              "numbers only below the header") from None
    names = header[1:] if header is not None and len(header) == width else None
    return make_record(data[:, 0], data[:, 1:].T, names)


def _numeric(row: Sequence[str]) -> bool:
    try:
        [float(c) for c in row]
    except ValueError:
        return False
    return True


@dataclass(frozen=True)
class FftPeaks:
    """Windowed-FFT peaks (rad/s, interpolated) and the plain FFT's bin spacing."""

    freqs: FloatArray
    bin_spacing: float


def fft_peaks(record: Record, fmin: float, fmax: float, rel_height: float = 0.05,
              pad: int = 16) -> FftPeaks:
    """Hann window, zero-padding x``pad``, parabolic interpolation of the log magnitude."""
    y = record.signals - record.signals.mean(axis=1, keepdims=True)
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

    def to_json(self) -> dict[str, Any]:
        """Plain JSON types; an uncertainty the fit could not estimate is null, never NaN."""
        return {
            "freqs": self.freqs.tolist(),
            "zeta": self.zetas.tolist(),
            "freqs_std": _finite(self.freqs_std),
            "zeta_std": _finite(self.zetas_std),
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
                "note": "1-sigma from the fit's covariance (white noise, right model order)",
            },
            "fft_peaks": self.fft.freqs.tolist(),
            "range_rad_s": [self.fmin, self.fmax],
            "record": {"n": self.n, "dt": self.dt, "duration": self.duration,
                       "signals": list(self.signals)},
        }


def _finite(a: FloatArray) -> list[float | None]:
    return [float(x) if math.isfinite(x) else None for x in a]


def _check_range(record: Record, fmin: float | None, fmax: float | None) -> tuple[float, float]:
    nyq = np.pi / record.dt
    lo = 2 * np.pi / record.duration if fmin is None else float(fmin)
    hi = 0.8 * nyq if fmax is None else float(fmax)
    if not (math.isfinite(lo) and lo > 0):
        raise DesignError("fmin", lo, "a positive frequency in rad/s")
    if not (math.isfinite(hi) and hi > 0):
        raise DesignError("fmax", hi, "a positive frequency in rad/s")
    if hi >= nyq:
        raise DesignError("fmax", hi, f"below the record's Nyquist frequency pi/dt = "
                          f"{nyq:.4g} rad/s", "sample faster")
    if lo >= hi:
        raise DesignError("fmin", lo, f"below fmax={hi:.4g} rad/s")
    need = 2 * np.pi / lo
    if record.duration < need * (1 - 1e-9):
        raise DesignError("record", f"{record.duration:.4g} s",
                          f"at least one period of fmin={lo:.4g} rad/s, {need:.4g} s",
                          "record longer or raise fmin")
    return lo, hi


def _pencil(y: FloatArray, dt: float, order: int | None) -> tuple[np.ndarray, int]:
    """Continuous-time poles lambda = log(z) / dt of the stacked-Hankel matrix pencil."""
    n = y.shape[1]
    L = n // 2
    H = np.vstack([np.lib.stride_tricks.sliding_window_view(row, L + 1) for row in y])
    _, sv, vh = np.linalg.svd(H, full_matrices=False)
    if order is None:
        floor = float(np.median(sv[sv.size // 2:]))
        order = int(np.sum(sv > max(4.0 * floor, 1e-10 * sv[0])))
    order = int(min(max(order, 2), MAX_ORDER, L - 1))
    V = vh[:order].conj().T
    z = np.linalg.eigvals(np.linalg.pinv(V[:-1]) @ V[1:])
    z = z[np.abs(z) > 0]
    return np.log(z.astype(complex)) / dt, order


def _basis(t: FloatArray, sig: FloatArray, wd: FloatArray) -> tuple[FloatArray, FloatArray]:
    e = np.exp(-np.outer(t, sig))
    return e * np.cos(np.outer(t, wd)), e * np.sin(np.outer(t, wd))


def _linear_fit(t: FloatArray, y: FloatArray, sig: FloatArray, wd: FloatArray) -> FloatArray:
    """Offset and (a, b) per mode for every signal: rows (signals, 1 + 2K)."""
    c, s = _basis(t, sig, wd)
    B = np.hstack([np.ones((t.size, 1)), np.stack((c, s), axis=2).reshape(t.size, -1)])
    coef, *_ = np.linalg.lstsq(B, y.T, rcond=None)
    return coef.T


def _model(theta: FloatArray, t: FloatArray, n_sig: int, K: int):
    sig, wd = theta[:K], theta[K:2 * K]
    lin = theta[2 * K:].reshape(n_sig, 1 + 2 * K)
    c, s = _basis(t, sig, wd)
    a, b = lin[:, 1::2], lin[:, 2::2]
    pred = lin[:, :1] + a @ c.T + b @ s.T
    return pred, c, s, a, b


def _nls(t: FloatArray, y: FloatArray, sig0: FloatArray, wd0: FloatArray):
    """Joint least squares of all signals; returns the solution and its covariance."""
    n_sig, K = y.shape[0], sig0.size
    lin0 = _linear_fit(t, y, sig0, wd0)
    x0 = np.concatenate((sig0, wd0, lin0.ravel()))
    n = t.size

    def res(x: FloatArray) -> FloatArray:
        return (_model(x, t, n_sig, K)[0] - y).ravel()

    def jac(x: FloatArray) -> FloatArray:
        _, c, s, a, b = _model(x, t, n_sig, K)
        J = np.zeros((n_sig, n, x.size))
        tc, ts = t[:, None] * c, t[:, None] * s
        for i in range(n_sig):     # a handful of signals: the samples are vectorized
            J[i, :, :K] = -(a[i] * tc + b[i] * ts)
            J[i, :, K:2 * K] = -a[i] * ts + b[i] * tc
            base = 2 * K + i * (1 + 2 * K)
            J[i, :, base] = 1.0
            J[i, :, base + 1:base + 1 + 2 * K:2] = c
            J[i, :, base + 2:base + 2 + 2 * K:2] = s
        return J.reshape(n_sig * n, x.size)

    sol = least_squares(res, x0, jac=jac, method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12,
                        max_nfev=200 * x0.size)
    r = sol.fun
    dof = max(r.size - x0.size, 1)
    s2 = float(r @ r) / dof
    J = jac(sol.x)
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = s2 * np.linalg.pinv(J.T @ J)
    return sol.x, cov, r.reshape(n_sig, n)


def identify(record: Record, n_modes: int | None = None, fmin: float | None = None,
             fmax: float | None = None, max_zeta: float = 0.5) -> Identification:
    """Natural frequencies (rad/s), damping ratios and their 1-sigma errors.

    ``n_modes``: report exactly this many (the strongest significant ones),
    else every significant mode in [fmin, fmax] (default: one period in the
    record .. 0.8 x Nyquist).
    """
    lo, hi = _check_range(record, fmin, fmax)
    if n_modes is not None and (isinstance(n_modes, bool) or not isinstance(n_modes, int)
                                or n_modes < 1):
        raise DesignError("modes", n_modes, "a positive integer number of modes")
    if n_modes is not None and record.n < 8 * n_modes + 8:
        raise DesignError("record", f"{record.n} samples",
                          f"at least {8 * n_modes + 8} samples for {n_modes} modes")
    t = record.t - record.t[0]
    scale = np.std(record.signals, axis=1)
    y = record.signals / scale[:, None]
    lam, order = _pencil(y - y.mean(axis=1, keepdims=True), record.dt,
                         None if n_modes is None else max(2 * n_modes + 2, 0))
    if n_modes is not None:
        # the asked order may be too small for what the record holds: take the larger
        lam_auto, order_auto = _pencil(y - y.mean(axis=1, keepdims=True), record.dt, None)
        if order_auto > order:
            lam, order = lam_auto, order_auto
    wn = np.abs(lam)
    zeta = -lam.real / np.where(wn > 0, wn, 1.0)
    # every oscillating pole is kept in the fit, in range or not: a mode left out
    # of the model would bias the others; only the reported ones must be in range
    keep = (lam.imag > 0) & (wn >= 0.25 * lo) & (lam.imag < np.pi / record.dt) \
        & (zeta < max_zeta) & (zeta > -0.2)
    sig, wd = _screen(t, y, -lam.real[keep], lam.imag[keep])
    if not np.any((np.hypot(sig, wd) >= lo) & (np.hypot(sig, wd) <= hi)):
        raise DesignError("record", "no oscillation found",
                          f"a free response with modes between {lo:.4g} and {hi:.4g} rad/s",
                          "the record may be noise at this length: record longer or cleaner")
    while True:
        x, cov, resid = _nls(t, y, sig, wd)
        K = sig.size
        sig, wd = x[:K], x[K:2 * K]
        lin = x[2 * K:].reshape(y.shape[0], 1 + 2 * K)
        amp = np.hypot(lin[:, 1::2], lin[:, 2::2])
        strength = np.sqrt(np.sum(amp**2, axis=0))
        wn = np.hypot(sig, wd)
        bad = (strength < SIGNIFICANCE * _amp_std(cov, lin, K, y.shape[0])) \
            | (sig / wn >= max_zeta) | (wd <= 0)
        if not bad.any() or bad.all():
            break
        # drop the weakest offender and refit: the others' estimates move with it
        worst = np.flatnonzero(bad)[np.argmin(strength[bad])]
        sig, wd = np.delete(sig, worst), np.delete(wd, worst)
    zeta = sig / wn
    idx = np.flatnonzero(~bad & (wn >= lo) & (wn <= hi))
    if idx.size == 0:
        raise DesignError("record", "no significant mode",
                          f"a free response with modes between {lo:.4g} and {hi:.4g} rad/s",
                          "the record may be noise at this length: record longer or cleaner")
    if n_modes is not None:
        if idx.size < n_modes:
            raise DesignError("modes", n_modes, f"at most the {idx.size} significant modes "
                              "this record holds in range")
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
    return Identification(
        freqs=wn[idx], zetas=zeta[idx], freqs_std=f_std, zetas_std=z_std,
        amplitudes=amp[:, idx] * scale[:, None], signals=record.names, order=order,
        residual_rms=np.sqrt(np.mean(resid**2, axis=1)) * scale,
        fft=fft_peaks(record, lo, hi), fmin=lo, fmax=hi, duration=record.duration,
        dt=record.dt, n=record.n)


def _screen(t: FloatArray, y: FloatArray, sig: FloatArray,
            wd: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Drop the pencil's noise poles by a cheap linear fit: weakest insignificant first."""
    while sig.size > 1:
        c, s = _basis(t, sig, wd)
        B = np.hstack([np.ones((t.size, 1)), np.stack((c, s), axis=2).reshape(t.size, -1)])
        coef, *_ = np.linalg.lstsq(B, y.T, rcond=None)
        r = y.T - B @ coef
        s2 = np.sum(r**2, axis=0) / max(t.size - B.shape[1], 1)     # per signal
        ginv = np.linalg.pinv(B.T @ B)
        a, b = coef[1::2], coef[2::2]                                 # (K, signals)
        strength = np.sqrt(np.sum(a**2 + b**2, axis=1))
        # var of the amplitude norm: sum over signals of (g^T cov g), g the unit direction
        da, db = np.diag(ginv)[1::2], np.diag(ginv)[2::2]
        cab = np.diag(ginv, 1)[1::2]
        var = np.sum(s2 * (a**2 * da[:, None] + b**2 * db[:, None]
                           + 2 * a * b * cab[:, None]), axis=1) / np.maximum(strength**2, 1e-300)
        bad = strength < SIGNIFICANCE * np.sqrt(var)
        if not bad.any():
            break
        worst = np.flatnonzero(bad)[np.argmin(strength[bad])]
        sig, wd = np.delete(sig, worst), np.delete(wd, worst)
    return sig, wd


def _amp_std(cov: FloatArray, lin: FloatArray, K: int, n_sig: int) -> FloatArray:
    """Standard error of each mode's amplitude norm over all signals (delta method)."""
    out = np.empty(K)
    for k in range(K):
        rows, grad = [], []
        for s in range(n_sig):
            base = 2 * K + s * (1 + 2 * K)
            ia, ib = base + 1 + 2 * k, base + 2 + 2 * k
            rows += [ia, ib]
            grad += [lin[s, 1 + 2 * k], lin[s, 2 + 2 * k]]
        g = np.asarray(grad)
        norm = float(np.linalg.norm(g))
        g = g / norm if norm > 0 else g
        out[k] = math.sqrt(max(float(g @ cov[np.ix_(rows, rows)] @ g), 0.0))
    return out


def free_response_record(t: ArrayLike, signals: ArrayLike, noise: float = 0.0,
                         seed: int | None = 0, names: Sequence[str] | None = None) -> Record:
    """A record with white noise of std ``noise`` x each signal's rms added (for tests, demos)."""
    ys = np.atleast_2d(np.asarray(signals, dtype=float))
    rng = np.random.default_rng(seed)
    rmsv = np.sqrt(np.mean(ys**2, axis=1, keepdims=True))
    return make_record(t, ys + noise * rmsv * rng.standard_normal(ys.shape), names)
