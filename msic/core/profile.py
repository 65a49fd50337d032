"""Piecewise-constant acceleration profiles: the common currency of every command.

An MSIC (Eq. 2 of the paper), a TORB bang-coast-bang, a shaped command or a
drive's tick-by-tick playback are all the same object here: breakpoints
``t`` (``n + 1`` increasing edges, starting at ``t[0]``) and the constant jib
acceleration ``a`` (``n`` values, m/s^2) on each interval ``[t[k], t[k+1])``.
Outside ``[t[0], t[-1]]`` the acceleration is zero.

Velocity and position are exact integrals (piecewise linear / quadratic), so
sampling at a drive's rate never accumulates integration error.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from msic.errors import InputError
from msic.types import FloatArray

__all__ = ["Profile", "cruise_profile", "steps_profile"]


@dataclass(frozen=True)
class Profile:
    """Piecewise-constant acceleration ``a[k]`` on ``[t[k], t[k+1])``."""

    t: FloatArray
    a: FloatArray
    v0: float = 0.0
    x0: float = 0.0
    h: FloatArray | None = None
    """Interval lengths, if known more exactly than ``diff(t)`` (kept by :meth:`then`, so a
    negated copy of a stage cancels its velocity to the last bit)."""
    _v_edges: FloatArray = field(init=False, repr=False, compare=False)
    _x_edges: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        a = np.asarray(self.a, dtype=float)
        if t.ndim != 1 or a.ndim != 1 or t.size != a.size + 1:
            raise InputError("profile", f"{t.size} edges / {a.size} values",
                              "n + 1 breakpoints for n acceleration values")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(a))):
            raise InputError("profile", "non-finite entry", "finite times and accelerations")
        if np.any(np.diff(t) < 0):
            raise InputError("profile.t", "decreasing breakpoints", "non-decreasing times")
        # accumulate in extended precision: steps of a large command cancel to a small
        # velocity, and the end velocity / distance must still be exact to ~1e-15
        h = np.diff(t) if self.h is None else np.asarray(self.h, dtype=float)
        if h.shape != a.shape:
            raise InputError("profile.h", f"{h.size} lengths", f"{a.size} interval lengths")
        object.__setattr__(self, "h", h)
        h = h.astype(np.longdouble)
        al = a.astype(np.longdouble)
        vl = self.v0 + np.concatenate(([0.0], np.cumsum(al * h)))
        xl = self.x0 + np.concatenate(([0.0], np.cumsum(vl[:-1] * h + 0.5 * al * h**2)))
        v_edges, x_edges = vl.astype(float), xl.astype(float)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "_v_edges", v_edges)
        object.__setattr__(self, "_x_edges", x_edges)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def v_edges(self) -> FloatArray:
        """Velocity at every breakpoint ``t`` (m/s), read-only."""
        v = self._v_edges.view()
        v.flags.writeable = False
        return v

    @property
    def v_end(self) -> float:
        return float(self._v_edges[-1])

    @property
    def x_end(self) -> float:
        return float(self._x_edges[-1])

    @property
    def a_peak(self) -> float:
        return float(np.max(np.abs(self.a))) if self.a.size else 0.0

    def jumps(self) -> tuple[FloatArray, FloatArray]:
        """Times and sizes of the acceleration discontinuities (Eq. 2's A_k - A_{k-1}).

        Includes the final drop back to zero at ``t[-1]``, so the sizes sum to 0.
        """
        padded = np.concatenate(([0.0], self.a, [0.0]))
        return self.t.copy(), np.diff(padded)

    def _locate(self, times: ArrayLike) -> tuple[FloatArray, NDArray[np.intp], FloatArray]:
        tt = np.asarray(times, dtype=float)
        k = np.clip(np.searchsorted(self.t, tt, side="right") - 1, 0, self.a.size - 1)
        return tt, k, np.clip(tt, self.t[0], self.t[-1]) - self.t[k]

    def accel(self, times: ArrayLike) -> FloatArray:
        tt, k, _ = self._locate(times)
        inside = (tt >= self.t[0]) & (tt < self.t[-1])
        return np.where(inside, self.a[k], 0.0)

    def velocity(self, times: ArrayLike) -> FloatArray:
        tt, k, s = self._locate(times)
        return self._v_edges[k] + self.a[k] * s

    def position(self, times: ArrayLike) -> FloatArray:
        tt, k, s = self._locate(times)
        x = self._x_edges[k] + self._v_edges[k] * s + 0.5 * self.a[k] * s**2
        # beyond the end the jib coasts at the end velocity
        return x + np.where(tt > self.t[-1], (tt - self.t[-1]) * self.v_end, 0.0)

    def sample(self, rate: float, t_end: float | None = None) -> tuple[FloatArray, ...]:
        """Times, acceleration, velocity and position at ``rate`` Hz from ``t[0]``."""
        if not (np.isfinite(rate) and rate > 0):
            raise InputError("rate", rate, "a positive, finite sample rate in Hz")
        stop = self.t[-1] if t_end is None else t_end
        n = int(np.floor((stop - self.t[0]) * rate + 1e-9)) + 1
        times = self.t[0] + np.arange(n) / rate
        return times, self.accel(times), self.velocity(times), self.position(times)

    def then(self, other: Profile) -> Profile:
        """This profile followed by ``other`` (shifted to start where this one ends)."""
        shift = self.t[-1] - other.t[0]
        return Profile(np.concatenate((self.t, other.t[1:] + shift)),
                       np.concatenate((self.a, other.a)), self.v0, self.x0,
                       np.concatenate((self.h, other.h)))


def steps_profile(amplitudes: ArrayLike, dtau: float, t0: float = 0.0) -> Profile:
    """Equidistant steps of length ``dtau`` (the MSIC of Eq. 2, tau_k = (k-1) dtau).

    Parameters
    ----------
    amplitudes : array_like
        ``A_k``, m/s^2.
    dtau : float
        Step length, s.
    t0 : float
        Start time, s.

    Returns
    -------
    Profile
    """
    amps = np.asarray(amplitudes, dtype=float)
    return Profile(t0 + dtau * np.arange(amps.size + 1), amps, h=np.full(amps.size, float(dtau)))


def cruise_profile(duration: float) -> Profile:
    """Zero acceleration for ``duration`` seconds (a one-interval placeholder).

    Parameters
    ----------
    duration : float
        Seconds (negative counts as 0).

    Returns
    -------
    Profile
    """
    return Profile(np.array([0.0, max(duration, 0.0)]), np.array([0.0]))
