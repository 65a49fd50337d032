"""Response of the plant to a piecewise-constant jib acceleration: exact, and two references.

Exact path (no ODE solver).  Each mode of Eq. 1 with damping,
``q'' + 2 zeta w q' + w^2 q = p u''``, driven by the jumps c_j of ``u''`` at
t_j (Eq. 2) is, with lambda = (-zeta + i beta) w, beta = sqrt(1 - zeta^2)::

    q(t)  = p / w^2 [A(t) - Re((1 - i zeta / beta) G(t))]
    q'(t) = -p / w^2 Re((1 - i zeta / beta) lambda G(t))
    G(t)  = sum_{t_j <= t} c_j exp(lambda (t - t_j))

(A(t) = sum_{t_j <= t} c_j is the acceleration in force; this is Eq. 3-4
summed in closed form, damped).  G at the jumps obeys the one-step recurrence
``G_k = G_{k-1} exp(lambda (t_k - t_{k-1})) + c_k``, solved here as a cumulative
sum in blocks: within a block, G_k = exp(lambda (t_k - t_ref)) (carry +
cumsum c_j exp(-lambda (t_j - t_ref))), the block short enough that
exp(zeta w (t_k - t_ref)) stays below e^30 (no overflow, and the rounding
error stays at eps times the current magnitude).  A sample then needs only the
G of the last jump before it, so the cost is O((jumps + samples) x modes),
not their product: a drive's 1 kHz tick grid is as cheap as the seven steps
of an MSIC.

References by scipy.integrate.solve_ivp (the linear equations in physical
coordinates, and the large-angle equations) live in :mod:`msic.plant.model.ode_reference`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from msic.core.modal import check_modes
from msic.core.profile import Profile
from msic.errors import DesignError, InputError
from msic.plant.model.slosh_model import ModalModel
from msic.types import FloatArray

__all__ = ["ComplexArray", "MAX_SAMPLES", "RECORD_DT", "RECORD_T_END", "Response",
           "default_times", "modal_response", "record_times", "simulate"]

ComplexArray = NDArray[np.complex128]

RECORD_T_END = 8.0
"""The paper's record: 801 samples at 0.01 s (section 4.2.1)."""
RECORD_DT = 0.01
_BLOCK_DECAY = 30.0


MAX_SAMPLES = 10_000_000
"""Samples of one record at most (80 MB per signal)."""


def record_times(t_end: float = RECORD_T_END, dt: float = RECORD_DT, t0: float = 0.0) -> FloatArray:
    """Sample times t0, t0 + dt, ..., t_end (801 for the paper's defaults).

    Parameters
    ----------
    t_end, dt, t0 : float
        End, interval and start, s.

    Returns
    -------
    ndarray

    Raises
    ------
    InputError
        ``dt`` not positive, ``t_end`` not after ``t0``, or more than
        ``MAX_SAMPLES`` samples.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise InputError("dt", dt, "a positive, finite sample interval in s")
    if not (np.isfinite(t_end) and t_end > t0):
        raise InputError("t_end", t_end, f"a finite end time after t0={t0:g} s")
    n = int(np.floor((t_end - t0) / dt + 1e-9)) + 1
    if n > MAX_SAMPLES:            # decided before allocating: 8 bytes per sample per array
        raise InputError("dt", dt, f"a sample interval giving at most {MAX_SAMPLES:.0e} "
                         f"samples over {t_end - t0:g} s (this gives {n:.3g}; dt >= "
                         f"{(t_end - t0) / (MAX_SAMPLES - 1):.3g} s)")
    if n < 2:
        raise InputError("dt", dt, f"a sample interval shorter than the record "
                         f"({t_end - t0:g} s)")
    return t0 + dt * np.arange(n)


def _jump_states(tj: FloatArray, cj: FloatArray, lam: ComplexArray, rate: float) -> ComplexArray:
    """G_k = sum_{j <= k} c_j exp(lam (t_k - t_j)) for every mode (rows) and jump (columns)."""
    n_j = tj.size
    G = np.empty((lam.size, n_j), dtype=complex)
    span = _BLOCK_DECAY / rate if rate > 0 else np.inf
    carry = np.zeros(lam.size, dtype=complex)
    t_prev = tj[0] if n_j else 0.0
    i0 = 0
    while i0 < n_j:
        t_ref = tj[i0]
        i1 = max(int(np.searchsorted(tj, t_ref + span, side="right")), i0 + 1)
        ds = tj[i0:i1] - t_ref
        carry = carry * np.exp(lam * (t_ref - t_prev))
        h = np.cumsum(cj[i0:i1] * np.exp(-lam[:, None] * ds), axis=1)
        G[:, i0:i1] = np.exp(lam[:, None] * ds) * (carry[:, None] + h)
        carry, t_prev = G[:, i1 - 1], tj[i1 - 1]
        i0 = i1
    return G


def _exp_grid(lam: ComplexArray, s: FloatArray, t_abs: float) -> ComplexArray:
    """exp(lam s) (modes x samples).

    On a uniform grid s = s0 + d j it is the outer product of two short tables,
    exp(lam d i) and exp(lam (s0 + d b j')), instead of one complex exponential
    per entry (the cost that dominates a 1 kHz record).
    """
    n = s.size
    if n > 64:
        d = (s[-1] - s[0]) / (n - 1)
        if d > 0 and np.max(np.abs(s - (s[0] + d * np.arange(n)))) \
                <= 8 * np.finfo(float).eps * t_abs:
            b = int(np.ceil(np.sqrt(n)))
            f = np.exp(lam[:, None] * (d * np.arange(b)))
            c = np.exp(lam[:, None] * (s[0] + d * b * np.arange(-(-n // b))))
            return (c[:, :, None] * f[:, None, :]).reshape(lam.size, -1)[:, :n]
    return np.exp(lam[:, None] * s)


def _sample_states(tj: FloatArray, cj: FloatArray, G: ComplexArray, lam: ComplexArray,
                   gain: ComplexArray, rate: float,
                   times: FloatArray) -> tuple[ComplexArray, FloatArray]:
    """gain G(t) = gain G_k exp(lam (t - t_k)) (k the last jump <= t) and A(t), per sample.

    Written exp(lam (t - r)) * exp(lam (r - t_k)) with r the start of the sample's
    block: the second factor once per (block, jump), the first on the block's grid.
    Blocks span at most 30 / max(zeta w) seconds, so neither factor overflows.
    """
    order = None if np.all(np.diff(times) >= 0) else np.argsort(times, kind="stable")
    ts = times if order is None else times[order]
    k = np.searchsorted(tj, ts, side="right") - 1
    W = np.zeros((lam.size, ts.size), dtype=complex)
    A = np.where(k >= 0, np.cumsum(cj)[np.maximum(k, 0)], 0.0)
    span = _BLOCK_DECAY / rate if rate > 0 else np.inf
    t_abs = float(np.max(np.abs(ts))) if ts.size else 0.0
    i0 = int(np.searchsorted(k, 0, side="left"))         # before the first jump: rest
    while i0 < ts.size:
        r = ts[i0]
        i1 = max(int(np.searchsorted(ts, r + span, side="right")), i0 + 1)
        kb = k[i0:i1]
        starts = np.flatnonzero(np.concatenate(([True], kb[1:] != kb[:-1])))
        uk = kb[starts]
        F = gain[:, None] * G[:, uk] * np.exp(lam[:, None] * (r - tj[uk]))
        W[:, i0:i1] = np.repeat(F, np.diff(np.append(starts, kb.size)), axis=1)
        W[:, i0:i1] *= _exp_grid(lam, ts[i0:i1] - r, t_abs)
        i0 = i1
    if order is not None:
        inv = np.empty_like(order)
        inv[order] = np.arange(order.size)
        W, A = W[:, inv], A[inv]
    return W, A


def modal_response(profile: Profile, freqs: ArrayLike, zetas: ArrayLike | None,
                   p: ArrayLike, times: ArrayLike, q0: ArrayLike | None = None,
                   qd0: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
    """Exact q_i(t), q_i'(t) (shape (modes, samples)) of Eq. 1 for ``profile``.

    ``q0``, ``qd0``: the modal state at ``profile.t[0]`` (default rest); the
    input is zero outside the profile.  Any breakpoints; vectorized over samples.

    Parameters
    ----------
    profile : Profile
    freqs : array_like
        Frequencies, rad/s.
    zetas : array_like or None
        Damping ratios [0].
    p : array_like
        Participation factors.
    times : array_like
        Sample times, s.
    q0, qd0 : array_like, optional
        Initial modal state.

    Returns
    -------
    (q, qdot) : tuple of ndarray

    Raises
    ------
    DesignError
        Bad modes (:func:`msic.core.modal.check_modes`) or sample times.
    """
    w, z = check_modes(freqs, zetas)
    pv = np.broadcast_to(np.asarray(p, dtype=float), w.shape)
    t = np.atleast_1d(np.asarray(times, dtype=float))
    if t.ndim != 1 or not np.all(np.isfinite(t)):
        raise DesignError("times", "array", "a 1-D array of finite sample times")
    tj, cj = profile.jumps()
    nz = cj != 0.0                  # a tick grid repeats values: those jumps add nothing
    tj, cj = tj[nz], cj[nz]
    beta = np.sqrt(1.0 - z**2)
    lam = (-z + 1j * beta) * w
    gain = 1.0 - 1j * z / beta
    if tj.size:
        rate = float(np.max(z * w))
        G = _jump_states(tj, cj, lam, rate)
        W, A = _sample_states(tj, cj, G, lam, gain, rate, t)
        c = (pv / w**2)[:, None]
        q = c * (A[None, :] - W.real)
        W *= lam[:, None]
        qd = -c * W.real
    else:
        q = np.zeros((w.size, t.size))
        qd = np.zeros_like(q)
    if q0 is not None or qd0 is not None:
        a0 = np.broadcast_to(np.asarray(0.0 if q0 is None else q0, dtype=float), w.shape)
        v0 = np.broadcast_to(np.asarray(0.0 if qd0 is None else qd0, dtype=float), w.shape)
        # free response through (q0, qd0) at t[0]: Re(Z e^{lam s}), Z = q0 - i (qd0 + zeta w q0)/w_d
        Z = a0 - 1j * (v0 + z * w * a0) / (w * beta)
        E = Z[:, None] * np.exp(lam[:, None] * (t - profile.t[0])[None, :])
        q = q + E.real
        qd = qd + (lam[:, None] * E).real
    return q, qd


@dataclass(frozen=True)
class Response:
    """Sampled response: the outputs, the modal state and (on demand) the jib's motion.

    ``eta_rel``: eta(W/2) relative to the container (the paper's eta), m;
    ``eta_abs``: the same point in the fixed frame; ``theta`` in rad.  ``x``:
    the physical coordinates (theta, y_1..y_N) per sample.
    """

    t: FloatArray
    theta: FloatArray
    eta_rel: FloatArray
    eta_abs: FloatArray
    profile: Profile = field(repr=False)
    q: FloatArray | None = field(default=None, repr=False)
    qdot: FloatArray | None = field(default=None, repr=False)
    x_given: FloatArray | None = field(default=None, repr=False)
    shapes: FloatArray | None = field(default=None, repr=False)

    # the jib's motion and x are computed when asked: a sweep needs neither
    @cached_property
    def accel(self) -> FloatArray:
        return self.profile.accel(self.t)

    @cached_property
    def velocity(self) -> FloatArray:
        return self.profile.velocity(self.t)

    @cached_property
    def position(self) -> FloatArray:
        return self.profile.position(self.t)

    @cached_property
    def x(self) -> FloatArray | None:
        if self.x_given is not None:
            return self.x_given
        return None if self.shapes is None or self.q is None else self.shapes @ self.q

    def output(self, name: str) -> FloatArray:
        names = {"theta": self.theta, "eta_rel": self.eta_rel, "eta": self.eta_rel,
                 "eta_abs": self.eta_abs}
        if name not in names:
            raise DesignError("output", name, "one of theta, eta_rel, eta_abs")
        return names[name]


def default_times(profile: Profile, t_end: float | None = None,
                  dt: float = RECORD_DT) -> FloatArray:
    """The paper's record from t = 0 (8 s at 0.01 s), stretched to cover a longer move.

    Parameters
    ----------
    profile : Profile
    t_end : float, optional
        Record end, s [8 s, or the move's end + 2 s].
    dt : float
        Sample interval, s.

    Returns
    -------
    ndarray
    """
    end = max(RECORD_T_END, float(profile.t[-1])) if t_end is None else t_end
    return record_times(end, dt, float(min(profile.t[0], 0.0)))


def simulate(model: ModalModel, profile: Profile, times: ArrayLike | None = None,
             q0: ArrayLike | None = None, qd0: ArrayLike | None = None) -> Response:
    """Exact linear response of ``model`` to ``profile`` at ``times`` [the paper's record].

    Parameters
    ----------
    model : ModalModel
    profile : Profile
        Jib acceleration u''.
    times : array_like, optional
        Sample times, s.
    q0, qd0 : array_like, optional
        Initial modal state [rest].

    Returns
    -------
    Response
        theta, eta and the jib motion at ``times``.
    """
    t = default_times(profile) if times is None else np.atleast_1d(np.asarray(times, float))
    q, qd = modal_response(profile, model.freqs, model.zetas, model.p, t, q0, qd0)
    return Response(t, model.theta @ q, model.eta_rel @ q, model.eta_abs @ q, profile, q, qd,
                    shapes=model.shapes)
