"""Classical input shapers (ZV, ZVD, EI), multimode by convolution, applied to TORB.

Sources: Singer & Seering 1990 ("Preshaping command inputs to reduce system vibration":
ZV, ZVD); Singhose, Seering & Singer 1994 ("Residual vibration reduction using vector
diagrams to generate shaping inputs": EI); Hyde 1990 (multimode); section 4.3 (Alshaya et al.).

Vocabulary (used by every comparator module):

- a *shaper* is a sequence of impulses ``amplitudes`` at ``times`` (``times[0] = 0``),
  amplitudes summing to 1 so a shaped command reaches the same velocity;
- its *percentage vibration* at a frequency ``w`` with damping ``zeta`` is the
  residual amplitude it leaves in that mode relative to one unit impulse::

      V(w, zeta) = exp(-zeta w t_n) |sum_k A_k exp(zeta w t_k) exp(i w_d t_k)|,
      w_d = w sqrt(1 - zeta^2)

  (the sum of Eq. 9a-b of the paper as one complex number);
- *shaping* a command convolves its acceleration with the impulses; a
  piecewise-constant :class:`~msic.core.profile.Profile` stays piecewise constant;
- the *shaped TORB* is the time-optimal rigid-body bang-coast-bang move (section 4.1)
  convolved with a shaper: the move time grows by the shaper's duration.  If the shaper
  has negative impulses, a partial sum of them can exceed 1, so the base TORB runs at
  ``a_max`` divided by the largest sum of consecutive impulses, keeping within ``a_max``.

The shapers (K = exp(-zeta pi / sqrt(1 - zeta^2)), T_d = 2 pi / w_d):

- ZV  (Singer & Seering 1990): [1, K] / (1 + K) at [0, T_d/2];
- ZVD (Singer & Seering 1990): [1, 2K, K^2] / (1 + K)^2 at [0, T_d/2, T_d];
- EI  (Singhose et al. 1994): three impulses with vibration ``v_tol`` at the modelling
  frequency, flat there (dV/dw = 0), zero at two frequencies either side.  Undamped it is
  [(1+V)/4, (1-V)/2, (1+V)/4] at [0, T/2, T]; damped, it is solved here exactly (six
  equations in six unknowns, by continuation in zeta from the undamped closed form).

A multimode shaper is the convolution of single-mode ones (2^N impulses for ZV, 3^N for
ZVD and EI): it cancels every mode it is built from.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import root

from msic.baselines.torb import Torb, torb
from msic.core.modal import check_modes
from msic.core.profile import Profile
from msic.errors import DesignError, check_positive
from msic.types import FloatArray

__all__ = [
    "EIShaper", "MERGE_TOL", "SHAPER_KINDS", "ShapedMove", "Shaper", "ei", "merge_events",
    "multimode", "percentage_vibration", "shape_profile", "shaped_torb", "single_shaper", "zv",
    "zvd",
]

SHAPER_KINDS = ("zv", "zvd", "ei")
MERGE_TOL = 1e-12
"""Impulses (or acceleration jumps) closer than this (s, relative to the span) are merged."""


@dataclass(frozen=True)
class Shaper:
    """Impulses ``amplitudes`` at ``times`` (sorted, ``times[0] == 0``)."""

    name: str
    times: FloatArray
    amplitudes: FloatArray

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    @property
    def n(self) -> int:
        return int(self.times.size)

    @property
    def peak_partial_sum(self) -> float:
        """Largest |sum| of consecutive impulses: a shaped step's peak per unit of the step.

        Over the running sums S (S_0 = 0): max_{j<k} |S_k - S_j| = max(S) - min(S)."""
        s = np.concatenate(([0.0], np.cumsum(self.amplitudes)))
        return float(np.max(s) - np.min(s))

    def vibration(self, freqs: ArrayLike, zetas: ArrayLike | None = None) -> FloatArray:
        """Percentage vibration V (module docstring), broadcast over ``freqs``."""
        w = np.asarray(freqs, dtype=float)
        z = np.zeros_like(w) if zetas is None else np.broadcast_to(np.asarray(zetas, float),
                                                                   w.shape)
        return percentage_vibration(self.times, self.amplitudes, w, z)

    def convolve(self, other: Shaper, name: str | None = None) -> Shaper:
        """The shaper that applies ``self`` then ``other`` (impulse times add)."""
        t = (self.times[:, None] + other.times[None, :]).ravel()
        a = (self.amplitudes[:, None] * other.amplitudes[None, :]).ravel()
        t, a = merge_events(t, a)
        return Shaper(name or f"{self.name}*{other.name}", t, a)

    def apply(self, profile: Profile) -> Profile:
        """``profile`` convolved with the impulses (still piecewise constant)."""
        return shape_profile(profile, self)


def percentage_vibration(times: ArrayLike, amplitudes: ArrayLike, freqs: ArrayLike,
                         zetas: ArrayLike) -> FloatArray:
    """exp(-zeta w t_n) |sum_k A_k exp(zeta w t_k + i w_d t_k)|, vectorized over frequencies.

    Parameters
    ----------
    times, amplitudes : array_like
        Impulse times (s, ``times[0] = 0``) and amplitudes.
    freqs, zetas : array_like
        Natural frequencies (rad/s) and their damping ratios, same shape.

    Returns
    -------
    ndarray
    """
    t = np.asarray(times, float)
    a = np.asarray(amplitudes, float)
    w = np.asarray(freqs, float)
    z = np.asarray(zetas, float)
    wd = w * np.sqrt(1.0 - z**2)
    # exp(zeta w (t_k - t_n)) rather than exp(zeta w t_k): no overflow for long shapers
    terms = np.exp((z * w)[..., None] * (t - t[-1]) + 1j * wd[..., None] * t)
    return np.abs(terms @ a)


def merge_events(times: ArrayLike, sizes: ArrayLike,
                 tol: float | None = None) -> tuple[FloatArray, FloatArray]:
    """Sort (time, size) pairs and add the sizes of coincident times.

    Parameters
    ----------
    times, sizes : array_like
        Event times (s) and sizes (impulse amplitudes or acceleration jumps).
    tol : float, optional
        Coincident: closer than this, s (default MERGE_TOL times the span, >= 1 s).

    Returns
    -------
    tuple of ndarray
        The distinct sorted times and their summed sizes.
    """
    t = np.asarray(times, float)
    c = np.asarray(sizes, float)
    order = np.argsort(t, kind="stable")
    t, c = t[order], c[order]
    span = max(float(t[-1] - t[0]), 1.0) if t.size else 1.0
    new = np.concatenate(([True], np.diff(t) > (MERGE_TOL * span if tol is None else tol)))
    idx = np.cumsum(new) - 1
    merged = np.zeros(int(idx[-1]) + 1 if t.size else 0)
    np.add.at(merged, idx, c)
    return t[new], merged


def _check_one(omega: float, zeta: float) -> tuple[float, float]:
    w, z = check_modes([omega], [zeta], name="omega")
    return float(w[0]), float(z[0])


def zv(omega: float, zeta: float = 0.0) -> Shaper:
    """Zero-vibration shaper (Singer & Seering 1990): two impulses, half a damped period apart.

    Parameters
    ----------
    omega, zeta : float
        Natural frequency (rad/s) and damping ratio.

    Returns
    -------
    Shaper
    """
    w, z = _check_one(omega, zeta)
    K = np.exp(-z * np.pi / np.sqrt(1 - z**2))
    td = 2 * np.pi / (w * np.sqrt(1 - z**2))
    return Shaper("ZV", np.array([0.0, td / 2]), np.array([1.0, K]) / (1 + K))


def zvd(omega: float, zeta: float = 0.0) -> Shaper:
    """Zero-vibration-derivative shaper (Singer & Seering 1990): three impulses over one period.

    Parameters
    ----------
    omega, zeta : float
        Natural frequency (rad/s) and damping ratio.

    Returns
    -------
    Shaper
    """
    w, z = _check_one(omega, zeta)
    K = np.exp(-z * np.pi / np.sqrt(1 - z**2))
    td = 2 * np.pi / (w * np.sqrt(1 - z**2))
    return Shaper("ZVD", np.array([0.0, td / 2, td]), np.array([1.0, 2 * K, K**2]) / (1 + K)**2)


@dataclass(frozen=True)
class EIShaper(Shaper):
    """An EI shaper with its two zero-vibration frequencies (rad/s)."""

    v_tol: float = 0.05
    zero_freqs: tuple[float, float] = (0.0, 0.0)


def _ei_equations(x: FloatArray, w: float, z: float, v_tol: float) -> FloatArray:
    """Residuals of the six EI conditions: |R(w)|^2 = v_tol^2, d|R|^2/dw = 0, R(w_lo) = R(w_hi) = 0.

    R(om) = sum_k A_k exp(zeta om (t_k - t_3) + i om sqrt(1 - zeta^2) t_k), so
    dR/dom = sum_k A_k (zeta (t_k - t_3) + i sqrt(1 - zeta^2) t_k) exp(...).
    """
    a1, a3, t2, t3, w_lo, w_hi = x
    t = np.array([0.0, t2, t3])
    a = np.array([a1, 1.0 - a1 - a3, a3])
    mu = z * (t - t3) + 1j * np.sqrt(1 - z**2) * t
    om = np.array([w, w_lo, w_hi])
    e = a * np.exp(om[:, None] * mu)
    r = e.sum(axis=1)
    dr = (e[0] * mu).sum()
    dv2 = 2.0 * (np.conj(r[0]) * dr).real
    return np.array([abs(r[0])**2 - v_tol**2, dv2 * w, r[1].real, r[1].imag,
                     r[2].real, r[2].imag])


def ei(omega: float, zeta: float = 0.0, v_tol: float = 0.05) -> EIShaper:
    """Extra-insensitive shaper (Singhose et al. 1994), exact with damping (module docstring).

    Parameters
    ----------
    omega, zeta, v_tol : float
        Natural frequency (rad/s), damping ratio, tolerable vibration V (0 < v_tol < 0.5).

    Returns
    -------
    EIShaper
    """
    w, z = _check_one(omega, zeta)
    v_tol = check_positive("v_tol", v_tol)
    if v_tol >= 0.5:
        raise DesignError("v_tol", v_tol, "a tolerable vibration 0 < v_tol < 0.5 (e.g. 0.05)")
    theta = np.arccos(-(1 - v_tol) / (1 + v_tol))
    x = np.array([(1 + v_tol) / 4, (1 + v_tol) / 4, np.pi / w, 2 * np.pi / w,
                  w * theta / np.pi, w * (2 * np.pi - theta) / np.pi])
    if z > 0:
        for zz in np.linspace(0.0, z, max(2, int(np.ceil(z / 0.02)) + 1))[1:]:
            sol = root(_ei_equations, x, args=(w, zz, v_tol), method="hybr",
                       options={"xtol": 1e-14})
            x = sol.x
        err = float(np.max(np.abs(_ei_equations(x, w, z, v_tol))))
        if not (err < 1e-11 and 0 < x[2] < x[3] and x[4] < w < x[5]
                and 0 < x[0] < 1 and 0 < x[1] < 1 and x[0] + x[1] < 1):
            raise DesignError("zeta", z, "a damping ratio for which an EI shaper exists",
                              f"the EI equations have no valid solution near the undamped "
                              f"one (equation error {err:.1e})")
    a1, a3, t2, t3, w_lo, w_hi = (float(v) for v in x)
    return EIShaper("EI", np.array([0.0, t2, t3]), np.array([a1, 1 - a1 - a3, a3]),
                    v_tol, (w_lo, w_hi))


def single_shaper(kind: str, omega: float, zeta: float = 0.0, v_tol: float = 0.05) -> Shaper:
    """One mode's shaper of ``kind``.

    Parameters
    ----------
    kind : {"zv", "zvd", "ei"}
    omega, zeta, v_tol : float
        Natural frequency (rad/s), damping ratio, EI's tolerable vibration (else ignored).

    Returns
    -------
    Shaper
    """
    if kind == "zv":
        return zv(omega, zeta)
    if kind == "zvd":
        return zvd(omega, zeta)
    if kind == "ei":
        return ei(omega, zeta, v_tol)
    raise DesignError("shaper", kind, "one of " + ", ".join(SHAPER_KINDS))


def multimode(kind: str, freqs: ArrayLike, zetas: ArrayLike | None = None,
              v_tol: float = 0.05) -> Shaper:
    """The convolution of one ``kind`` shaper per mode (Hyde 1990): 2^N or 3^N impulses.

    Parameters
    ----------
    kind : {"zv", "zvd", "ei"}
    freqs, zetas : array_like
        Natural frequencies (rad/s); damping ratios, one or one per mode (default 0).
    v_tol : float
        EI's tolerable vibration.

    Returns
    -------
    Shaper
    """
    w, z = check_modes(freqs, zetas)
    parts = [single_shaper(kind, float(wi), float(zi), v_tol) for wi, zi in zip(w, z, strict=True)]
    out = parts[0]
    for p in parts[1:]:
        out = out.convolve(p)
    return Shaper(f"{kind.upper()}x{w.size}" if w.size > 1 else kind.upper(),
                  out.times, out.amplitudes)


def shape_profile(profile: Profile, shaper: Shaper) -> Profile:
    """Convolve a piecewise-constant acceleration with impulses: jumps shifted and scaled.

    Parameters
    ----------
    profile : Profile
        Acceleration command, m/s^2.
    shaper : Shaper

    Returns
    -------
    Profile
    """
    jt, jc = profile.jumps()
    t = (jt[:, None] + shaper.times[None, :]).ravel()
    c = (jc[:, None] * shaper.amplitudes[None, :]).ravel()
    t, c = merge_events(t, c)
    a = np.cumsum(c)[:-1]
    return Profile(t, a, profile.v0, profile.x0)


@dataclass(frozen=True)
class ShapedMove:
    """TORB convolved with a shaper: the whole move and its acceleration stage."""

    shaper: Shaper
    base: Torb
    a_max: float

    @property
    def a_base(self) -> float:
        return self.base.a_max

    @property
    def v_cruise(self) -> float:
        return self.base.v_cruise

    @property
    def tau_a(self) -> float:
        """Length of the shaped acceleration stage: TORB's plus the shaper's duration."""
        return self.base.tau_a + self.shaper.duration

    @property
    def T(self) -> float:
        return self.base.T + self.shaper.duration

    @cached_property
    def profile(self) -> Profile:
        return shape_profile(self.base.profile, self.shaper)

    @cached_property
    def stage(self) -> Profile:
        """The acceleration stage alone (TORB's first bang, shaped)."""
        b = self.base
        return shape_profile(Profile(np.array([0.0, b.tau_a]), np.array([b.a_max])), self.shaper)

    @property
    def a_peak(self) -> float:
        return self.profile.a_peak


def shaped_torb(shaper: Shaper, a_max: float, v_max: float, distance: float) -> ShapedMove:
    """TORB convolved with ``shaper``, its base acceleration lowered until the result keeps a_max.

    All-positive impulses keep TORB at ``a_max``; otherwise the base starts at ``a_max /
    peak_partial_sum``, scaled by ``a_max / peak`` of the shaped move until it fits (the
    windows can overlap on a short move, so the peak is measured, not assumed).

    Parameters
    ----------
    shaper : Shaper
    a_max, v_max, distance : float
        Acceleration (m/s^2) and velocity (m/s) limits of the shaped move; its distance, m.

    Returns
    -------
    ShapedMove
    """
    a_max = check_positive("a_max", a_max, "m/s^2")
    peak = shaper.peak_partial_sum
    if not peak > 0:
        raise DesignError("shaper", shaper.name, "impulses with a nonzero sum")
    a_b = a_max / (1.0 if peak <= 1.0 + 1e-12 else peak)   # all-positive impulses sum to 1
    for _ in range(50):
        mv = ShapedMove(shaper, torb(a_b, v_max, distance), a_max)
        got = mv.profile.a_peak
        if got <= a_max * (1 + 1e-12):
            return mv
        a_b *= a_max / got * (1 - 1e-12)
    raise DesignError("shaper", shaper.name, f"a shaper whose shaped TORB keeps a_max={a_max:g}")
