"""Reference responses of the plant by scipy.integrate.solve_ivp, to check the exact path.

Integrated interval by interval, so no step straddles a discontinuity of the
jib acceleration u'':

- the linear equations of :mod:`msic.plant.model.slosh_model` in physical
  coordinates, ``M x'' + C x' + K x = -b u''`` (:func:`simulate_linear_ode`),
  to check the closed form of :func:`msic.plant.model.simulate.simulate`;
- the full large-angle equations of its mechanical model (sin/cos of the swing
  angle theta, the centripetal and Coriolis terms of the sliding masses,
  Lagrange's equations; the sloshing itself stays the linear mechanical model
  of Graham & Rodriguez 1952 / Ibrahim 2005 ch. 7), :func:`simulate_nonlinear`,
  to show where the linear design stops being valid.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp

from msic.core.profile import Profile
from msic.errors import DesignError
from msic.plant.model.simulate import Response, default_times
from msic.plant.model.slosh_model import ModalModel
from msic.types import FloatArray

__all__ = ["simulate_linear_ode", "simulate_nonlinear"]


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
    w = float(model.freqs.max())
    return rtol * 1e-3 * np.concatenate((scale, w * scale))


def _check_full(model: ModalModel) -> None:
    if model.locked or model.pendulum is None or model.shapes.shape[0] != model.n_modes:
        raise DesignError("model", "truncated or locked",
                          "the full swinging model (msic.plant.model.slosh_model.modal_model)")


def simulate_linear_ode(model: ModalModel, profile: Profile, times: ArrayLike | None = None,
                        rtol: float = 1e-10, atol: float | None = None,
                        method: str = "DOP853", merge: bool = True) -> Response:
    """The linear equations ``M x'' + C x' + K x = -b u''`` integrated by solve_ivp.

    ``merge``: integrate across breakpoints where u'' does not change (else one
    solve per interval of the profile, as for a drive's tick grid taken as given).

    Parameters
    ----------
    model : ModalModel
        The full (untruncated, unlocked) model.
    profile : Profile
    times : array_like, optional
        Sample times, s.
    rtol, atol : float
        solve_ivp tolerances.
    method : str
        solve_ivp method.
    merge : bool

    Returns
    -------
    Response

    Raises
    ------
    DesignError
        A truncated or locked model, or a failed integration.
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

    Parameters
    ----------
    model : ModalModel
        The full (untruncated, unlocked) model.
    profile : Profile
    times : array_like, optional
        Sample times, s.
    rtol, atol : float
        solve_ivp tolerances.
    method : str
        solve_ivp method.

    Returns
    -------
    Response

    Raises
    ------
    DesignError
        A truncated or locked model, or a failed integration.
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
