"""Uniformly sampled records for identification: reading, validating, decimating.

A record is a time column (s) and one or more signals sampled on it.  The
fit in :mod:`msic.plant.identification.identify` costs memory in proportion to the samples it
uses, so a record longer than ``FIT_SAMPLES`` is decimated first by an
integer factor ``q`` through a linear-phase FIR anti-alias filter
(``scipy.signal.firwin`` / ``upfirdn``).  Only the samples where the filter
fully overlaps the record are kept: there an LTI filter maps a sum of damped
sinusoids onto the same poles with changed complex amplitudes, so the
decimated record is still exactly in the model class; the amplitudes are
corrected afterwards by the filter's gain at each pole
(:func:`filter_gain`).
"""

from __future__ import annotations

import csv
import math
from array import array
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from msic.errors import InputError
from msic.types import FloatArray

__all__ = [
    "BAND_FRACTION", "Decimated", "FIT_SAMPLES", "MIN_SAMPLES", "Record", "STOPBAND_DB",
    "UNIFORM_TOL", "anti_alias_taps", "band_limit", "decimate", "decimation_factor", "filter_gain",
    "free_response_record", "make_record", "read_record", "scaled_rms", "scaled_std",
]

MIN_SAMPLES = 16
UNIFORM_TOL = 1e-3
"""Largest deviation of a sample interval from the mean, as a fraction of it."""
FIT_SAMPLES = 16384
"""Most samples per signal the fit uses; longer records are decimated to this."""
BAND_FRACTION = 0.8
"""Highest frequency of interest, as a fraction of the (decimated) Nyquist frequency."""
STOPBAND_DB = 60.0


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
                raise InputError("signal", nm, "one of the record's columns: "
                                  + ", ".join(self.names))
            idx.append(self.names.index(nm))
        return Record(self.t, self.signals[idx], tuple(names))


def make_record(t: ArrayLike, signals: ArrayLike, names: Sequence[str] | None = None) -> Record:
    """A validated record: at least 16 samples, strictly increasing, uniformly sampled.

    Parameters
    ----------
    t : array_like
        Times, s.
    signals : array_like
        One row per signal (or one signal).
    names : sequence of str, optional
        Signal names [y1, y2, ...].

    Returns
    -------
    Record

    Raises
    ------
    InputError
        Too few samples, non-finite values, times not increasing or not uniform,
        a constant signal, or names that do not match.
    """
    tt = np.asarray(t, dtype=float)
    ys = np.atleast_2d(np.asarray(signals, dtype=float))
    if tt.ndim != 1 or tt.size == 0:
        raise InputError("record", "empty", "a time column with samples")
    if ys.shape[1] != tt.size:
        raise InputError("record", f"{ys.shape[1]} signal samples / {tt.size} times",
                          "one value per time in every signal")
    if ys.shape[0] == 0:
        raise InputError("record", "no signals", "a time column and at least one signal")
    if tt.size < MIN_SAMPLES:
        raise InputError("record", f"{tt.size} samples", f"at least {MIN_SAMPLES} samples")
    if not (np.all(np.isfinite(tt)) and np.all(np.isfinite(ys))):
        raise InputError("record", "non-finite value", "finite times and signal values")
    d = np.diff(tt)
    if np.any(d <= 0):
        i = int(np.flatnonzero(d <= 0)[0])
        raise InputError("record.t", f"t[{i + 1}]={tt[i + 1]:.6g} after {tt[i]:.6g}",
                          "strictly increasing times")
    dt = (tt[-1] - tt[0]) / (tt.size - 1)
    if np.max(np.abs(d - dt)) > UNIFORM_TOL * dt:
        raise InputError("record.t", f"intervals {d.min():.6g}..{d.max():.6g} s",
                          "uniform sampling", "resample the record onto a uniform grid")
    flat = [i for i in range(ys.shape[0]) if np.ptp(ys[i]) == 0]
    nm = tuple(names) if names is not None else tuple(f"y{i + 1}" for i in range(ys.shape[0]))
    if len(nm) != ys.shape[0]:
        raise InputError("record", f"{len(nm)} names / {ys.shape[0]} signals", "one name each")
    if flat:
        raise InputError("signal", nm[flat[0]], "a signal that varies (this one is constant)")
    return Record(tt, ys, nm)


def read_record(path: str | Path) -> Record:
    """A CSV: first column time (s), then one or more signals; an optional header row.

    Lines starting with '#' are comments.  Columns are named from the header
    (else y1, y2, ...).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Record

    Raises
    ------
    InputError
        The file unreadable, not CSV, empty, or its rows not numbers.
    """
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            header, width, values = _parse(csv.reader(fh), str(path))
    except OSError as exc:
        raise InputError("record", str(path), f"a readable CSV file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise InputError("record", str(path), "a text CSV file") from None
    if width == 0:
        raise InputError("record", str(path), "a CSV with a time column and samples (it is empty)")
    if not values:
        raise InputError("record", str(path), "samples below the header (none found)")
    if width < 2:
        raise InputError("record", str(path), "a time column and at least one signal column")
    data = np.frombuffer(values, dtype=float).reshape(-1, width)
    names = header[1:] if header is not None and len(header) == width else None
    return make_record(data[:, 0], data[:, 1:].T, names)


def _parse(reader: Iterator[list[str]], path: str) -> tuple[list[str] | None, int, array]:
    """Rows streamed into one flat array of doubles (8 bytes a value, whatever the length)."""
    header: list[str] | None = None
    width = 0
    values = array("d")
    i = 0
    for raw in reader:
        if not raw or raw[0].lstrip().startswith("#"):
            continue
        r = [c.strip() for c in raw]
        if not any(r):
            continue
        if width == 0:
            width = len(r)
            if not _numeric(r):
                header, width = r, -1
                continue
        if width == -1:
            width = len(r)
        i += 1
        if len(r) != width:
            raise InputError("record", f"line with {len(r)} fields",
                              f"{width} fields on every line (data row {i})")
        try:
            values.extend([float(c) for c in r])
        except ValueError:
            raise InputError("record", f"data row {i}: {','.join(r)}",
                              "numbers only below the header") from None
    if width == -1:
        width = len(header or ())
    return header, width, values


def _numeric(row: Sequence[str]) -> bool:
    try:
        [float(c) for c in row]
    except ValueError:
        return False
    return True


def free_response_record(t: ArrayLike, signals: ArrayLike, noise: float = 0.0,
                         seed: int | None = 0, names: Sequence[str] | None = None) -> Record:
    """A record with white noise of std ``noise`` x each signal's rms added (for tests, demos).

    Parameters
    ----------
    t : array_like
        Times, s.
    signals : array_like
        Clean signals.
    noise : float
        Noise std as a fraction of each signal's rms.
    seed : int, optional
    names : sequence of str, optional

    Returns
    -------
    Record

    Raises
    ------
    InputError
        As for :func:`make_record`.
    """
    ys = np.atleast_2d(np.asarray(signals, dtype=float))
    rng = np.random.default_rng(seed)
    rmsv = scaled_rms(ys)[:, None]
    return make_record(t, ys + noise * rmsv * rng.standard_normal(ys.shape), names)


def _peak(signals: FloatArray) -> FloatArray:
    peak = np.max(np.abs(signals), axis=1)
    return np.where(peak > 0, peak, 1.0)


def scaled_rms(signals: FloatArray) -> FloatArray:
    """Each row's rms, without under- or overflow of the squares (signals of 1e-300, 1e300).

    Parameters
    ----------
    signals : ndarray, (S, n)

    Returns
    -------
    ndarray
    """
    peak = _peak(signals)
    return peak * np.sqrt(np.mean((signals / peak[:, None]) ** 2, axis=1))


def scaled_std(signals: FloatArray) -> FloatArray:
    """Each row's standard deviation, computed the same way.

    Parameters
    ----------
    signals : ndarray, (S, n)

    Returns
    -------
    ndarray
    """
    peak = _peak(signals)
    return peak * np.std(signals / peak[:, None], axis=1)


def decimation_factor(n: int) -> int:
    """The integer factor that brings ``n`` samples within ``FIT_SAMPLES``.

    Parameters
    ----------
    n : int

    Returns
    -------
    int
        1 if no decimation is needed.
    """
    return max(1, math.ceil(n / FIT_SAMPLES))


def band_limit(record: Record) -> float:
    """Highest fmax (rad/s) the fit can serve on this record, after any decimation.

    Parameters
    ----------
    record : Record

    Returns
    -------
    float
    """
    return BAND_FRACTION * np.pi / (record.dt * decimation_factor(record.n))


def anti_alias_taps(q: int) -> FloatArray:
    """Kaiser-window lowpass for decimation by ``q``: flat to BAND_FRACTION of the
    new Nyquist, ``STOPBAND_DB`` down where aliases would land in that band.

    Parameters
    ----------
    q : int
        Decimation factor.

    Returns
    -------
    ndarray
        FIR taps.
    """
    from scipy.signal import firwin, kaiserord

    edge = BAND_FRACTION / q                        # passband edge, x original Nyquist
    width = 2.0 * (1.0 / q - edge)                  # stopband from (2 - BAND_FRACTION)/q
    numtaps, beta = kaiserord(STOPBAND_DB, width)
    return firwin(numtaps | 1, 1.0 / q, window=("kaiser", beta))


@dataclass(frozen=True)
class Decimated:
    """The samples a fit uses, the factor and FIR that made them, and the offset."""

    record: Record
    factor: int
    taps: FloatArray
    """Empty when the record is used as it is."""


def decimate(record: Record, q: int | None = None) -> Decimated:
    """The record filtered and decimated by ``q`` (default: down to ``FIT_SAMPLES``).

    Output sample k is the filter's full-overlap output at original sample
    q k + m - 1 (m taps): the transient where the filter hangs over the
    record's start is dropped, so every kept sample is exactly the record's
    damped sinusoids seen through the filter.

    Parameters
    ----------
    record : Record
    q : int, optional
        Decimation factor.

    Returns
    -------
    Decimated

    Raises
    ------
    InputError
        ``q`` that leaves too few samples.
    """
    q = decimation_factor(record.n) if q is None else int(q)
    if q <= 1:
        return Decimated(record, 1, np.empty(0))
    from scipy.signal import upfirdn

    h = anti_alias_taps(q)
    m = h.size
    first = math.ceil((m - 1) / q)                  # first output index fully inside
    last = (record.n - 1) // q                      # last one that uses only real samples
    if last - first + 1 < MIN_SAMPLES:
        raise InputError("record", f"{record.n} samples",
                          f"at least {(MIN_SAMPLES + first) * q} samples to decimate by {q}")
    y = upfirdn(h, record.signals, up=1, down=q, axis=1)[:, first:last + 1]
    t = record.t[np.arange(first, last + 1) * q]
    return Decimated(Record(t, np.ascontiguousarray(y), record.names), q, h)


def filter_gain(taps: FloatArray, lam: ArrayLike, dt: float) -> NDArray[np.complex128]:
    """Complex gain the decimating filter applies to the mode exp(lam t) (1 if no filter).

    y_f[k] = sum_j h_j y[k - j]; for y = A exp(lam k dt) that is A exp(lam k dt) H,
    H = sum_j h_j exp(-lam j dt).

    Parameters
    ----------
    taps : ndarray
        FIR taps (empty: no filter).
    lam : array_like
        Mode exponents, 1/s (complex).
    dt : float
        Sample interval, s.

    Returns
    -------
    ndarray
        Complex gains.
    """
    lam = np.asarray(lam, dtype=complex)
    if taps.size == 0:
        return np.ones(lam.shape, dtype=complex)
    j = np.arange(taps.size)
    return np.exp(-np.multiply.outer(lam, j) * dt) @ taps
