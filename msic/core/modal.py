"""Closed-form modal response to piecewise-constant jib acceleration.

Each mode obeys Eq. 1 of the paper, extended with modal damping ``zeta``::

    q'' + 2 zeta w q' + w^2 q = p u''(t)

A piecewise-constant ``u''`` is a sum of steps of size ``c_j`` at times
``t_j`` (Eq. 2), so by Duhamel's integral (Eq. 3-4, here damped)::

    q(t)  = p / w^2 * sum_j c_j S(w, zeta, t - t_j)
    q'(t) = p / w   * sum_j c_j D(w, zeta, t - t_j)

with the dimensionless unit-step terms (w_d = w sqrt(1 - zeta^2))::

    S = 1 - exp(-zeta w s) (cos(w_d s) + zeta / sqrt(1 - zeta^2) sin(w_d s))
    D = exp(-zeta w s) sin(w_d s) / sqrt(1 - zeta^2)

which reduce to Eq. 7a (1 - cos) and Eq. 7b (sin) for zeta = 0.  Everything
broadcasts: many frequencies times many steps in one numpy expression.

The residual amplitude of a mode left with state (q, q') and no further input
is the envelope of its free oscillation, ``sqrt(q^2 + ((q' + zeta w q)/w_d)^2)``,
Eq. 11's term for zeta = 0.  It is normalized, where a ratio is wanted, by
``|p| v / w``: the residual of an instant velocity step to ``v`` (an unshaped
jib), so a normalized residual of 0.05 is the 5 % of input-shaping practice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from msic.core.profile import Profile
from msic.errors import DesignError
from msic.types import FloatArray

__all__ = [
    "ModalState", "RESIDUAL_LIMIT", "W_RANGE", "check_modes", "jump_state", "modal_state",
    "mode_poles", "normalized_residual", "residual_amplitude", "step_terms",
]

RESIDUAL_LIMIT = 1e-9
"""A mode counts as at rest when its normalized residual is at most this (of v / w):
the bar every zero-vibration design here must meet, in continuous time or on the grid."""


W_RANGE = (1e-3, 1e5)
"""Natural frequencies the designer takes, rad/s: periods from 63 us to 1.7 h."""


def check_modes(freqs: ArrayLike, zetas: ArrayLike | None = None,
                name: str = "freqs") -> tuple[FloatArray, FloatArray]:
    """Validated (freqs, zetas) arrays: positive, finite, distinct; 0 <= zeta < 1.

    Parameters
    ----------
    freqs : array_like
        Natural frequencies, rad/s.
    zetas : array_like, optional
        One damping ratio, or one per frequency [0].
    name : str
        The parameter named in errors.

    Returns
    -------
    (freqs, zetas) : tuple of ndarray

    Raises
    ------
    DesignError
        Not numbers, not positive and finite, outside ``W_RANGE``, repeated, or
        damping outside [0, 1).
    """
    try:
        w = np.atleast_1d(np.asarray(freqs, dtype=float))
    except (TypeError, ValueError):
        raise DesignError(name, freqs, "a list of numbers in rad/s") from None
    if w.ndim != 1 or w.size == 0:
        raise DesignError(name, freqs, "at least one natural frequency in rad/s")
    bad = ~np.isfinite(w) | (w <= 0)
    if bad.any():
        raise DesignError(name, float(w[bad][0]), "positive, finite frequencies in rad/s")
    out = (w < W_RANGE[0]) | (w > W_RANGE[1])
    if out.any():
        raise DesignError(name, float(w[out][0]),
                          f"frequencies from {W_RANGE[0]:g} to {W_RANGE[1]:g} rad/s (a slower "
                          "mode needs a move of hours, a faster one a drive rate above 100 kHz)")
    ws = np.sort(w)
    close = np.flatnonzero(np.diff(ws) <= 1e-9 * ws[1:])
    if close.size:
        raise DesignError(name, float(ws[close[0]]), "distinct frequencies (this one is repeated)")
    if zetas is None:
        z = np.zeros_like(w)
    else:
        z = np.atleast_1d(np.asarray(zetas, dtype=float))
        if z.size == 1:
            z = np.full_like(w, z[0])
        if z.shape != w.shape:
            raise DesignError("zeta", zetas, f"one damping ratio, or one per frequency ({w.size})")
        badz = ~np.isfinite(z) | (z < 0) | (z >= 1)
        if badz.any():
            raise DesignError("zeta", float(z[badz][0]), "damping ratios with 0 <= zeta < 1")
    return w, z


def step_terms(w: ArrayLike, zeta: ArrayLike, s: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """(S, D) of the module docstring; zero for s < 0 (the Heaviside factor).

    Parameters
    ----------
    w, zeta, s : array_like
        Frequency (rad/s), damping ratio, time since the step (s); broadcast.

    Returns
    -------
    (S, D) : tuple of ndarray
    """
    w, zeta, s = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (w, zeta, s)))
    beta = np.sqrt(1.0 - zeta**2)
    sp = np.maximum(s, 0.0)
    decay = np.exp(-zeta * w * sp)
    phase = w * beta * sp
    c, sn = np.cos(phase), np.sin(phase)
    on = s > 0
    S = np.where(on, 1.0 - decay * (c + zeta / beta * sn), 0.0)
    D = np.where(on, decay * sn / beta, 0.0)
    return S, D


@dataclass(frozen=True)
class ModalState:
    """Modal coordinates at ``t`` per unit participation (p = 1), one per frequency."""

    t: float
    freqs: FloatArray
    zetas: FloatArray
    q: FloatArray
    qdot: FloatArray

    @property
    def amplitude(self) -> FloatArray:
        """Free-oscillation envelope (Eq. 11's per-mode term for zeta = 0)."""
        return residual_amplitude(self.q, self.qdot, self.freqs, self.zetas)


def jump_state(times: ArrayLike, sizes: ArrayLike, freqs: ArrayLike, zetas: ArrayLike,
               t: float) -> tuple[FloatArray, FloatArray]:
    """q(t), q'(t) (p = 1) for acceleration jumps ``sizes`` at ``times``.

    Broadcasts ``freqs``/``zetas`` (any shape) against the jumps on a new last
    axis.  One complex exponential per (frequency, jump): with
    Z = sum_j c_j exp((-zeta + i beta) w s_j), sum_j c_j S_j = sum c - Re Z - zeta/beta Im Z
    and sum_j c_j D_j = Im Z / beta (jumps after ``t`` are dropped: Heaviside).

    Parameters
    ----------
    times, sizes : array_like
        Jump instants (s) and sizes (m/s^2).
    freqs, zetas : array_like
        Frequencies (rad/s) and damping ratios.
    t : float
        Evaluation time, s.

    Returns
    -------
    (q, qdot) : tuple of ndarray
        Shaped like ``freqs``.
    """
    w = np.asarray(freqs, dtype=float)
    z = np.asarray(zetas, dtype=float)
    s = t - np.asarray(times, dtype=float)
    c = np.where(s >= 0, np.asarray(sizes, dtype=float), 0.0)
    s = np.maximum(s, 0.0)
    beta = np.sqrt(1.0 - z**2)
    lam = (-z + 1j * beta) * w
    if np.any(z):
        Z = np.exp(lam[..., None] * s) @ c
    else:                                   # undamped: skip the real part of the exponent
        Z = np.exp(1j * (w[..., None] * s)) @ c
    q = (c.sum() - Z.real - (z / beta) * Z.imag) / w**2
    return q, Z.imag / (beta * w)


def modal_state(profile: Profile, freqs: ArrayLike, zetas: ArrayLike | None = None,
                t: float | None = None) -> ModalState:
    """State of every mode at ``t`` (default: the profile's end), input zero after it.

    Parameters
    ----------
    profile : Profile
    freqs : array_like
        Frequencies, rad/s.
    zetas : array_like, optional
        Damping ratios [0].
    t : float, optional
        Evaluation time, s.

    Returns
    -------
    ModalState
    """
    w = np.asarray(freqs, dtype=float)
    z = np.zeros_like(w) if zetas is None else np.broadcast_to(np.asarray(zetas, float), w.shape)
    t_eval = profile.t[-1] if t is None else float(t)
    times, sizes = profile.jumps()
    q, qd = jump_state(times, sizes, w, z, t_eval)
    return ModalState(t_eval, w, np.asarray(z), q, qd)


def residual_amplitude(q: ArrayLike, qdot: ArrayLike, freqs: ArrayLike,
                       zetas: ArrayLike) -> FloatArray:
    """Envelope of the free oscillation from (q, q'): sqrt(q^2 + ((q' + zeta w q)/w_d)^2).

    Parameters
    ----------
    q, qdot : array_like
        Modal displacement and velocity (p = 1).
    freqs, zetas : array_like
        Frequencies (rad/s) and damping ratios.

    Returns
    -------
    ndarray
    """
    q = np.asarray(q, float)
    w = np.asarray(freqs, float)
    z = np.asarray(zetas, float)
    wd = w * np.sqrt(1.0 - z**2)
    return np.hypot(q, (np.asarray(qdot, float) + z * w * q) / wd)


def normalized_residual(profile: Profile, freqs: ArrayLike, zetas: ArrayLike | None = None,
                        v_ref: float | None = None) -> FloatArray:
    """Residual amplitude over that of an instant velocity step to ``v_ref`` (|p| v / w).

    ``v_ref`` defaults to the largest |velocity| the profile reaches.

    Parameters
    ----------
    profile : Profile
    freqs : array_like
        Frequencies, rad/s.
    zetas : array_like, optional
        Damping ratios [0].
    v_ref : float, optional
        Reference velocity, m/s.

    Returns
    -------
    ndarray
        One ratio per frequency.

    Raises
    ------
    DesignError
        ``v_ref`` (given or found) not positive.
    """
    w = np.asarray(freqs, float)
    st = modal_state(profile, w, zetas)
    if v_ref is None:
        v_ref = float(np.max(np.abs(profile._v_edges)))
    if not v_ref > 0:
        raise DesignError("v_ref", v_ref, "a positive reference velocity")
    return st.amplitude * w / v_ref


def mode_poles(freqs: ArrayLike, zetas: ArrayLike) -> NDArray[np.complex128]:
    """The modes' poles lambda_i = (-zeta_i + j sqrt(1 - zeta_i^2)) w_i.

    Parameters
    ----------
    freqs : array_like
        Natural frequencies w_i, rad/s.
    zetas : array_like
        Damping ratios zeta_i (< 1), broadcast against ``freqs``.

    Returns
    -------
    ndarray of complex
        One pole per mode, in the upper half-plane.
    """
    w = np.asarray(freqs, dtype=float)
    z = np.asarray(zetas, dtype=float)
    return (-z + 1j * np.sqrt(1 - z**2)) * w
