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

References (scipy.integrate.solve_ivp, integrated interval by interval so no
step straddles a discontinuity of u''):

- the same linear equations in physical coordinates, ``M x'' + C x' + K x
  = -b u''`` (:func:`simulate_linear_ode`), to check the closed form;
- the full large-angle equations of the mechanical model of
  :mod:`msic.plant.slosh_model` (sin/cos of theta, the centripetal and Coriolis
  terms of the sliding masses, Lagrange's equations; the sloshing itself stays
  the linear mechanical model of Graham & Rodriguez 1952 / Ibrahim 2005 ch. 7),
  :func:`simulate_nonlinear`, to show where the linear design stops being valid.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from msic.core.modal import check_modes
from msic.core.profile import Profile
from msic.errors import DesignError
from msic.plant.slosh_model import ModalModel

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

RECORD_T_END = 8.0
"""The paper's record: 801 samples at 0.01 s (section 4.2.1)."""
RECORD_DT = 0.01
_BLOCK_DECAY = 30.0


MAX_SAMPLES = 10_000_000
"""Samples of one record at most (80 MB per signal)."""


def record_times(t_end: float = RECORD_T_END, dt: float = RECORD_DT, t0: float = 0.0) -> FloatArray:
    """Sample times t0, t0 + dt, ..., t_end (801 for the paper's defaults)."""
    if not (np.isfinite(dt) and dt > 0):
        raise DesignError("dt", dt, "a positive, finite sample interval in s")
    if not (np.isfinite(t_end) and t_end > t0):
        raise DesignError("t_end", t_end, f"a finite end time after t0={t0:g} s")
    n = int(np.floor((t_end - t0) / dt + 1e-9)) + 1
    if n > MAX_SAMPLES:            # decided before allocating: 8 bytes per sample per array
        raise DesignError("dt", dt, f"a sample interval giving at most {MAX_SAMPLES:.0e} "
                          f"samples over {t_end - t0:g} s (this gives {n:.3g}; dt >= "
                          f"{(t_end - t0) / (MAX_SAMPLES - 1):.3g} s)")
    if n < 2:
        raise DesignError("dt", dt, f"a sample interval shorter than the record "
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


def modal_response(profile: Profile, omegas: ArrayLike, zetas: ArrayLike | None,
                   p: ArrayLike, times: ArrayLike, q0: ArrayLike | None = None,
                   qd0: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
    """Exact q_i(t), q_i'(t) (shape (modes, samples)) of Eq. 1 for ``profile``.

    ``q0``, ``qd0``: the modal state at ``profile.t[0]`` (default rest); the
    input is zero outside the profile.  Any breakpoints; vectorized over samples.
    """
    w, z = check_modes(omegas, zetas)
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
    """The paper's record from t = 0 (8 s at 0.01 s), stretched to cover a longer move."""
    end = max(RECORD_T_END, float(profile.t[-1])) if t_end is None else t_end
    return record_times(end, dt, float(min(profile.t[0], 0.0)))


def simulate(model: ModalModel, profile: Profile, times: ArrayLike | None = None,
             q0: ArrayLike | None = None, qd0: ArrayLike | None = None) -> Response:
    """Exact linear response of ``model`` to ``profile`` at ``times`` [the paper's record]."""
    t = default_times(profile) if times is None else np.atleast_1d(np.asarray(times, float))
    q, qd = modal_response(profile, model.omegas, model.zetas, model.p, t, q0, qd0)
    return Response(t, model.theta @ q, model.eta_rel @ q, model.eta_abs @ q, profile, q, qd,
                    shapes=model.shapes)


def _segments(profile: Profile, merge: bool = True) -> tuple[FloatArray, FloatArray]:
    """Edges where u'' changes and the value after each (the last is 0: the final drop).

    ``merge=False`` keeps every breakpoint (a solver restarted at each drive tick).
    """
    after = np.concatenate((profile.a, [0.0]))
    before = np.concatenate(([0.0], profile.a))
    keep = (after != before) | (not merge)
    keep[-1] = True
    return profile.t[keep], after[keep]


def _integrate(rhs, n: int, profile: Profile, times: FloatArray, rtol: float,
               atol: float | FloatArray, method: str, merge: bool = True) -> FloatArray:
    """State (2n, samples) from rest, one solve_ivp per constant-u'' interval."""
    edges, vals = _segments(profile, merge)
    t_stop = max(float(times.max()), float(edges[-1]))
    bounds = np.concatenate((edges, [t_stop]))
    out = np.zeros((2 * n, times.size))
    y = np.zeros(2 * n)
    for i, a in enumerate(vals):
        t_a, t_b = bounds[i], bounds[i + 1]
        last = i == vals.size - 1
        sel = np.flatnonzero((times >= t_a) & ((times <= t_b) if last else (times < t_b)))
        if t_b <= t_a:
            out[:, sel] = y[:, None]
            continue
        # the interval's end is always evaluated: it is the next interval's start
        ends_on_sample = bool(sel.size) and times[sel[-1]] == t_b
        t_eval = times[sel] if ends_on_sample else np.append(times[sel], t_b)
        sol = solve_ivp(rhs, (t_a, t_b), y, method=method, t_eval=t_eval, rtol=rtol,
                        atol=atol, args=(a,))
        if not sol.success:
            raise DesignError("solve_ivp", sol.message, "a successful integration",
                              "loosen rtol or shorten the record")
        out[:, sel] = sol.y[:, :sel.size]
        y = sol.y[:, -1]
    return out


def _atol(model: ModalModel, profile: Profile, rtol: float, atol: float | None) -> FloatArray:
    """Absolute tolerance scaled to each coordinate's static deflection under a_peak."""
    if atol is not None:
        return np.asarray(atol, dtype=float)
    M, K, b = model.matrices()
    xs = np.abs(np.linalg.solve(K, b)) * max(profile.a_peak, 1e-12)
    scale = np.maximum(xs, 1e-6 * xs.max())
    w = float(model.omegas.max())
    return rtol * 1e-3 * np.concatenate((scale, w * scale))


def _check_full(model: ModalModel) -> None:
    if model.locked or model.pendulum is None or model.shapes.shape[0] != model.n_modes:
        raise DesignError("model", "truncated or locked",
                          "the full swinging model (msic.plant.slosh_model.modal_model)")


def simulate_linear_ode(model: ModalModel, profile: Profile, times: ArrayLike | None = None,
                        rtol: float = 1e-10, atol: float | None = None,
                        method: str = "DOP853", merge: bool = True) -> Response:
    """The linear equations ``M x'' + C x' + K x = -b u''`` integrated by solve_ivp.

    ``merge``: integrate across breakpoints where u'' does not change (else one
    solve per interval of the profile, as for a drive's tick grid taken as given).
    """
    _check_full(model)
    t = default_times(profile) if times is None else np.atleast_1d(np.asarray(times, float))
    M, K, b = model.matrices()
    C = model.damping_matrix()
    n = b.size
    Minv = np.linalg.inv(M)
    A_k, A_c, A_b = Minv @ K, Minv @ C, Minv @ b

    def rhs(_t: float, y: FloatArray, a: float) -> FloatArray:
        x, v = y[:n], y[n:]
        return np.concatenate((v, -A_k @ x - A_c @ v - A_b * a))

    st = _integrate(rhs, n, profile, t, rtol, _atol(model, profile, rtol, atol), method, merge)
    x = st[:n]
    liq = model.pendulum.liquid  # type: ignore[union-attr]
    eta = liq.wall_gain @ x[1:]
    return Response(t, x[0], eta, eta + model.params.W / 2 * x[0], profile, x_given=x)


def simulate_nonlinear(model: ModalModel, profile: Profile, times: ArrayLike | None = None,
                       rtol: float = 1e-9, atol: float | None = None,
                       method: str = "DOP853") -> Response:
    """The large-angle pendulum with the sloshing masses (module docstring), by solve_ivp.

    Lagrange's equations of the mechanical model, x = (theta, y_1..y_N)::

        [J_b + sum m (y^2 + s^2)] theta'' + sum m s y'' + 2 theta' sum m y y'
            + u'' (S cos theta - sum m y sin theta) + g (S sin theta + sum m y cos theta) = 0
        m_n (y_n'' + s_n theta'' + u'' cos theta - theta'^2 y_n + g sin theta) + k_n y_n = 0

    plus the linear model's modal damping.  ``eta_abs`` is the exact vertical
    displacement of the wall's surface point, ``eta_rel`` the linear sloshing's.
    """
    _check_full(model)
    pend = model.pendulum
    assert pend is not None
    t = default_times(profile) if times is None else np.atleast_1d(np.asarray(times, float))
    liq, g = pend.liquid, model.params.g
    m, s, kn = liq.masses, pend.s_n, liq.stiffness
    S, Jb = pend.first_moment, pend.j_body
    C = model.damping_matrix()
    n = m.size + 1

    def rhs(_t: float, y: FloatArray, a: float) -> FloatArray:
        th, yy = y[0], y[1:n]
        thd, yd = y[n], y[n + 1:]
        c, sn = np.cos(th), np.sin(th)
        M = np.zeros((n, n))
        M[0, 0] = Jb + m @ (yy**2 + s**2)
        M[0, 1:] = M[1:, 0] = m * s
        M[1:, 1:] = np.diag(m)
        f = np.empty(n)
        f[0] = -(2 * thd * (m @ (yy * yd)) + a * (S * c - (m @ yy) * sn)
                 + g * (S * sn + (m @ yy) * c))
        f[1:] = -m * (a * c - thd**2 * yy + g * sn) - kn * yy
        f -= C @ y[n:]
        return np.concatenate((y[n:], np.linalg.solve(M, f)))

    st = _integrate(rhs, n, profile, t, rtol, _atol(model, profile, rtol, atol), method)
    x = st[:n]
    th = x[0]
    eta = liq.wall_gain @ x[1:]
    depth_surface = model.params.hinge_to_bottom - model.params.h
    eta_abs = (model.params.W / 2 * np.sin(th) + depth_surface * (1 - np.cos(th))
               + eta * np.cos(th))
    return Response(t, th, eta, eta_abs, profile, x_given=x)
