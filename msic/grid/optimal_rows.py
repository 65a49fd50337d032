"""The optimal digital command's constraint rows: linear in the per-tick accelerations.

A drive holds one acceleration ``a_j`` per tick ``[j T_s, (j + 1) T_s)``
(``T_s = 1 / rate``); the rows here are in ``x = a / a_max``:

- rest of mode ``i`` at the end ``t_n = n T_s`` (the paper's Eq. 3-4 set to
  zero, with damping): with the pole ``lambda = (-zeta + i sqrt(1 - zeta^2)) w``
  and ``E_j = exp(lambda (t_n - t_j))`` the mode's complex residual is
  ``Z = sum_j a_j (E_j - E_{j+1})`` -- the S and D step terms (Eq. 7a-b) of each
  tick's rectangular pulse, one column per tick -- and the normalized residual
  (:mod:`msic.core.modal`) is ``|Z| / (sqrt(1 - zeta^2) w v_ref)``;
- ZVD: ``w dZ / dw = 0`` (Eq. 12 on the grid);
- a robustness band: ``|Z| <= tol`` at sampled frequencies ``w' = r w`` is
  convex, not linear, so it is imposed by cutting planes
  ``Re(Z(w') exp(-i phi)) <= tol``, one per row ``(w', zeta', phi)`` of a cut
  array: an outer polygon at each band's ends to start with, and tangents at
  ``phi = arg Z`` wherever a solution still exceeds the tolerance;
- a jerk limit ``|a_{j+1} - a_j| <= j_max T_s``, from rest and back to rest.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy import sparse

from msic.core.modal import mode_poles
from msic.core.profile import Profile
from msic.grid.optimal_options import OptimalOptions
from msic.types import FloatArray

__all__ = ["BAND_MARGIN", "BAND_STEP", "CUT_SIDES", "band_excess", "band_rows", "initial_cuts",
           "jerk_rows", "rest_rows", "tick_profile"]

BAND_MARGIN = 1e-3
"""The band's rows impose tol (1 - BAND_MARGIN) and a command passes with |Z| <= tol
(1 - BAND_MARGIN / 2) at the checked frequencies, so between them (BAND_STEP apart in
phase, an overshoot of ~BAND_STEP^2 / 8 relative) it stays below tol."""
BAND_STEP = 0.05
"""Largest phase step (rad) of a band's residual between checked frequencies."""
CUT_SIDES = 8
"""Cuts added at a frequency found over the limit: the tangent and CUT_SIDES - 1 rotations."""


def tick_profile(a: ArrayLike, rate: float, t0: float = 0.0) -> Profile:
    """A Profile with one interval per tick (lengths exactly ``1 / rate``).

    Parameters
    ----------
    a : array_like
        Acceleration held in each tick, m/s^2.
    rate : float
        Tick rate, Hz.
    t0 : float
        Time of the first tick edge, s.

    Returns
    -------
    Profile
        ``a.size`` intervals of length ``1 / rate`` from ``t0``.
    """
    a = np.asarray(a, float)
    ts = 1.0 / rate
    return Profile(t0 + ts * np.arange(a.size + 1), a, h=np.full(a.size, ts))


def _pulse_terms(lam: FloatArray, n: int, ts: float) -> FloatArray:
    """E_j - E_{j+1} for j = 0..n-1 per frequency: (F, n) complex; E_j = exp(lam (n - j) ts)."""
    s = ts * np.arange(n, -1, -1, dtype=float)
    E = np.exp(lam[:, None] * s[None, :])
    return E[:, :-1] - E[:, 1:]


def _pulse_terms_dw(lam: FloatArray, n: int, ts: float) -> FloatArray:
    """w d/dw of the same: w dE/dw = lam s E."""
    s = ts * np.arange(n, -1, -1, dtype=float)
    E = lam[:, None] * s[None, :] * np.exp(lam[:, None] * s[None, :])
    return E[:, :-1] - E[:, 1:]




def rest_rows(w: FloatArray, z: FloatArray, n: int, ts: float, a_max: float,
              v_ref: float, zvd: bool) -> FloatArray:
    """Re/Im rows whose values (at x = a / a_max) are the normalized residual's components.

    Parameters
    ----------
    w, z : FloatArray
        Natural frequencies (rad/s) and damping ratios of the modes.
    n : int
        Ticks.
    ts : float
        Tick length T_s, s.
    a_max, v_ref : float
        Acceleration limit (m/s^2) and the velocity (m/s) the residual is normalized by.
    zvd : bool
        Add the rows of ``w dZ / dw`` (Eq. 12).

    Returns
    -------
    FloatArray
        ``(2 F, n)`` rows (``4 F`` with ``zvd``) for ``F`` modes: Re then Im.
    """
    lam = mode_poles(w, z)
    norm = (a_max / (np.sqrt(1 - z**2) * w * v_ref))[:, None]
    P = _pulse_terms(lam, n, ts) * norm
    blocks = [P.real, P.imag]
    if zvd:
        dP = _pulse_terms_dw(lam, n, ts) * norm
        blocks += [dP.real, dP.imag]
    return np.vstack(blocks)


def _band_grid(w: FloatArray, z: FloatArray, opts: OptimalOptions, duration: float = 0.0
               ) -> tuple[FloatArray, FloatArray]:
    """The sampled frequencies of every mode's band and their damping.

    At least ``band_samples`` per band, and dense enough for a command of this
    ``duration``: its residual turns by w' duration radians per unit of w', so
    the frequency step is kept below ``BAND_STEP / duration``.
    """
    wb, zb = [], []
    for wi, zi, (lo, hi) in zip(w, z, opts.bands(w.size), strict=True):
        k = max(opts.band_samples, int(np.ceil((hi - lo) * wi * duration / BAND_STEP)) + 1)
        wb.append(wi * (1.0 + np.linspace(lo, hi, k)))
        zb.append(np.full(k, zi))
    return np.concatenate(wb), np.concatenate(zb)


def _band_terms(wb: FloatArray, zb: FloatArray, n: int, ts: float, a_max: float,
                v_ref: float) -> FloatArray:
    """Complex rows: their value at x = a / a_max is the normalized residual vector at wb."""
    return _pulse_terms(mode_poles(wb, zb), n, ts) * (a_max / (np.sqrt(1 - zb**2) * wb
                                                         * v_ref))[:, None]


def band_rows(cuts: FloatArray, n: int, ts: float, a_max: float, v_ref: float,
              tol: float) -> tuple[FloatArray, FloatArray]:
    """Cutting planes Re(Z(w') exp(-i phi)) <= tol, one per row (w', zeta', phi) of ``cuts``.

    Parameters
    ----------
    cuts : FloatArray
        ``(K, 3)``: frequency (rad/s), damping ratio and direction (rad) of each cut.
    n : int
        Ticks.
    ts, a_max, v_ref : float
        Tick length (s), acceleration limit (m/s^2), normalizing velocity (m/s).
    tol : float
        Right-hand side of every cut (normalized residual).

    Returns
    -------
    rows : FloatArray
        ``(K, n)`` rows in x = a / a_max.
    rhs : FloatArray
        ``K`` times ``tol``.
    """
    P = _band_terms(cuts[:, 0], cuts[:, 1], n, ts, a_max, v_ref)
    rows = np.cos(cuts[:, 2])[:, None] * P.real + np.sin(cuts[:, 2])[:, None] * P.imag
    return rows, np.full(rows.shape[0], tol)


def initial_cuts(w: FloatArray, z: FloatArray, opts: OptimalOptions) -> FloatArray:
    """``band_sides`` directions at both ends of every band: an outer polygon of the circle.

    The rest of the band gets its cuts when a solution needs them
    (:func:`band_excess`), so every LP is a relaxation of the band.

    Parameters
    ----------
    w, z : FloatArray
        Natural frequencies (rad/s) and damping ratios of the modes.
    opts : OptimalOptions
        Its ``band`` (not None) and ``band_sides``.

    Returns
    -------
    FloatArray
        ``(2 F band_sides, 3)`` cut rows (w', zeta', phi).

    Raises
    ------
    InputError
        A band that is not one (lo, hi) or one per mode.
    """
    ends = np.array([(1.0 + lo, 1.0 + hi) for lo, hi in opts.bands(w.size)])
    wb, zb = (w[:, None] * ends).ravel(), np.repeat(z, 2)
    phi = 2 * np.pi * np.arange(opts.band_sides) / opts.band_sides
    return np.column_stack((np.repeat(wb, phi.size), np.repeat(zb, phi.size),
                            np.tile(phi, wb.size)))


def band_excess(w: FloatArray, z: FloatArray, opts: OptimalOptions, a: FloatArray, ts: float,
                a_max: float, v_ref: float) -> tuple[FloatArray, FloatArray]:
    """Where per-tick accelerations ``a`` exceed the band's tolerance.

    Parameters
    ----------
    w, z : FloatArray
        Natural frequencies (rad/s) and damping ratios of the modes.
    opts : OptimalOptions
        The band, its tolerance and samples.
    a : FloatArray
        Acceleration per tick, m/s^2.
    ts, a_max, v_ref : float
        Tick length (s), acceleration limit (m/s^2), normalizing velocity (m/s).

    Returns
    -------
    cuts : FloatArray
        Cut rows (w', zeta', phi) at the sampled frequencies over the tolerance:
        the tangent (phi = arg Z) and ``CUT_SIDES - 1`` rotations of it.
    excess : FloatArray
        |Z| at those frequencies.
    """
    wb, zb = _band_grid(w, z, opts, a.size * ts)
    Z = _band_terms(wb, zb, a.size, ts, a_max, v_ref) @ (a / a_max)
    bad = np.abs(Z) > opts.band_tol * (1 - 0.5 * BAND_MARGIN)
    # a coarse polygon around each tangent, so that the next vertex cannot simply turn
    # past a single cut
    phi = np.angle(Z[bad])[:, None] + 2 * np.pi * np.arange(CUT_SIDES)[None, :] / CUT_SIDES
    return (np.column_stack((np.repeat(wb[bad], CUT_SIDES), np.repeat(zb[bad], CUT_SIDES),
                             phi.ravel())), np.abs(Z[bad]))


def jerk_rows(n: int, j_max: float, ts: float, a_max: float, offset: int = 0,
              width: int | None = None) -> tuple[sparse.csr_array, FloatArray]:
    """|x_{j+1} - x_j| <= j_max T_s / a_max, with x_{-1} = x_n = 0: 2 (n + 1) sparse rows.

    Parameters
    ----------
    n : int
        Ticks.
    j_max, ts, a_max : float
        Jerk limit (m/s^3), tick length (s), acceleration limit (m/s^2).
    offset, width : int
        Column of the first tick among ``width`` variables (default: the ticks alone).

    Returns
    -------
    rows : scipy.sparse.csr_array
        ``(2 (n + 1), width)`` rows.
    rhs : FloatArray
        Their right-hand sides.
    """
    width = n if width is None else width
    D = sparse.diags_array([np.ones(n), -np.ones(n)], offsets=[0, -1], shape=(n + 1, n))
    D = sparse.hstack([sparse.csr_array((n + 1, offset)), D,
                       sparse.csr_array((n + 1, width - offset - n))]).tocsr()
    lim = np.full(n + 1, j_max * ts / a_max)
    return sparse.vstack([D, -D]).tocsr(), np.concatenate((lim, lim))
