"""Sloshing and swing at every tick: the optimal digital command's output rows, linear in a_j.

With the per-tick accelerations ``a_j`` held on ``[t_j, t_{j+1})`` each mode of
the crane model's Eq. 1, ``q_i'' + 2 zeta_i w_i q_i' + w_i^2 q_i = p_i u''``, is at
the tick edges ``t_k`` (the paper's Eq. 3-4 summed over the ticks so far, damped;
:mod:`msic.plant.simulate` in closed form)::

    q_i(t_k) = -(p_i / w_i^2) Re(g_i G_ik),   g_i = 1 - i zeta_i / beta_i,
    G_ik = sum_{j < k} a_j (E_i^(k - j) - E_i^(k - j - 1)),   E_i = exp(lambda_i T_s)

so ``G_i(k+1) = E_i G_ik + a_k (E_i - 1)``: two real states per mode and tick,
tied by sparse equality rows (the LP's size grows as ticks x modes, not
ticks^2 as dense convolution rows would), and the outputs ``eta(t_k) = sum_i
eta_i q_i(t_k)``, ``theta(t_k) = sum_i theta_i q_i(t_k)`` are one more variable
per tick and output, bounded by ``+-bound (1 - SPILL_MARGIN)``.  The check
(:func:`spill_peaks`) is independent of those rows: the per-tick outputs as a
direct convolution of the accelerations with each output's pulse response.

:func:`tightest_lp` turns a bounded LP into the smallest common fraction of the
bounds any command of that many ticks meets (minimize lambda with
``|output_k| <= lambda bound``): the figure a bound that is too tight is refused
with, and the points of the time-versus-bound curve.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from msic.core.modal import mode_poles
from msic.grid.optimal_options import SPILL_MARGIN, SpillBound
from msic.types import FloatArray

__all__ = ["output_kernels", "spill_ok", "spill_peaks", "spill_rows", "tightest_program"]


def _coefficients(w: FloatArray, z: FloatArray, spill: SpillBound, coef: FloatArray
                  ) -> np.ndarray:
    """kappa_i = -coef_i p_i g_i / w_i^2: output = sum_i Re(kappa_i G_i)."""
    beta = np.sqrt(1.0 - z**2)
    g = 1.0 - 1j * z / beta
    return -coef * np.asarray(spill.p, float) * g / w**2


def spill_rows(w: FloatArray, z: FloatArray, spill: SpillBound, n: int, ts: float,
               a_max: float, width: int, rest: bool = False
               ) -> tuple[sparse.csr_array, FloatArray, slice]:
    """The state recursion and output rows of ``n`` ticks, after ``width`` columns.

    Columns: the first ``n`` of the existing ``width`` are the ticks x = a / a_max;
    appended are the states (Re, Im of G / a_max per mode at t_1..t_n) and one
    output variable per bounded output and tick, ``e_k = output(t_k) / (bound (1 -
    SPILL_MARGIN))`` in [-1, 1].

    Parameters
    ----------
    w, z : FloatArray
        Natural frequencies (rad/s) and damping ratios of the designed modes.
    spill : SpillBound
        The bounds and the modes' participation and output coefficients.
    n : int
        Ticks.
    ts, a_max : float
        Tick length (s), acceleration limit (m/s^2).
    width : int
        Columns before the new ones (ticks first).
    rest : bool
        Fix the states at t_n to 0: ``G_in`` is the mode's complex residual ``Z`` of
        :mod:`msic.grid.optimal_rows`, so this is its rest (Eq. 3-4 set to zero) as
        bounds instead of dense rows.

    Returns
    -------
    rows : scipy.sparse.csr_array
        Equalities (right-hand side 0), ``width + new`` columns.
    bounds : FloatArray
        ``(new, 2)`` bounds of the new variables.
    outputs : slice
        The columns of the output variables.
    """
    F = w.size
    E = np.exp(mode_poles(w, z) * ts)
    d = E - 1.0
    n_s = 2 * F * n
    outs = spill.outputs()
    n_new = n_s + len(outs) * n
    k = np.arange(n)
    blocks_r, blocks_c, blocks_v = [], [], []

    def add(r: np.ndarray, c: np.ndarray, v: np.ndarray | float) -> None:
        blocks_r.append(r)
        blocks_c.append(c)
        blocks_v.append(np.broadcast_to(np.asarray(v, float), r.shape))

    for i in range(F):                      # a loop over modes only; ticks are vectorized
        re_row, im_row = 2 * i * n + k, (2 * i + 1) * n + k
        re_col, im_col = width + re_row, width + im_row
        add(re_row, re_col, 1.0)
        add(im_row, im_col, 1.0)
        add(re_row, k, -d[i].real)
        add(im_row, k, -d[i].imag)
        p = k[1:]
        # G_k - E G_(k-1): Re -(c Re - s Im), Im -(s Re + c Im)
        add(re_row[1:], re_col[p - 1], -E[i].real)
        add(re_row[1:], im_col[p - 1], E[i].imag)
        add(im_row[1:], re_col[p - 1], -E[i].imag)
        add(im_row[1:], im_col[p - 1], -E[i].real)
    for o, (_, coef, bound) in enumerate(outs):
        kap = _coefficients(w, z, spill, coef) * a_max / (bound * (1.0 - SPILL_MARGIN))
        row = n_s + o * n + k
        for i in range(F):
            add(row, width + 2 * i * n + k, kap[i].real)
            add(row, width + (2 * i + 1) * n + k, -kap[i].imag)
        add(row, width + row, -1.0)
    rows = sparse.csr_array((np.concatenate(blocks_v),
                             (np.concatenate(blocks_r), np.concatenate(blocks_c))),
                            shape=(n_new, width + n_new))
    bounds = np.vstack((np.tile([-np.inf, np.inf], (n_s, 1)),
                        np.tile([-1.0, 1.0], (len(outs) * n, 1))))
    if rest:
        bounds[n - 1: n_s: n] = 0.0
    return rows, bounds, slice(width + n_s, width + n_new)


def output_kernels(w: FloatArray, z: FloatArray, spill: SpillBound, n: int, ts: float
                   ) -> list[tuple[str, FloatArray, float]]:
    """Each bounded output's response at t_m to a unit pulse on the first tick, m = 1..n.

    Parameters
    ----------
    w, z : FloatArray
        Natural frequencies (rad/s) and damping ratios of the designed modes.
    spill : SpillBound
        Bounds and coefficients.
    n : int
        Ticks.
    ts : float
        Tick length, s.

    Returns
    -------
    list of (str, FloatArray, float)
        Name, the ``n`` kernel values (output per m/s^2), the bound.
    """
    lam = mode_poles(w, z)
    m = np.arange(n + 1, dtype=float)
    Em = np.exp(lam[:, None] * (ts * m[None, :]))
    P = Em[:, 1:] - Em[:, :-1]                      # E^m - E^(m-1), m = 1..n
    out = []
    for name, coef, bound in spill.outputs():
        kap = _coefficients(w, z, spill, coef)
        out.append((name, (kap[:, None] * P).real.sum(axis=0), bound))
    return out


def spill_peaks(w: FloatArray, z: FloatArray, spill: SpillBound, a: FloatArray, ts: float
                ) -> dict[str, float]:
    """Largest |output| over the tick edges t_1..t_n of per-tick accelerations ``a``.

    A direct convolution with each output's pulse response (:func:`output_kernels`),
    independent of the LP's state rows.

    Parameters
    ----------
    w, z : FloatArray
        Natural frequencies (rad/s) and damping ratios of the designed modes.
    spill : SpillBound
        Bounds and coefficients.
    a : FloatArray
        Acceleration per tick, m/s^2.
    ts : float
        Tick length, s.

    Returns
    -------
    dict of str to float
        Peak per bounded output ('eta' in m, 'theta' in rad).
    """
    n = a.size
    return {name: float(np.max(np.abs(np.convolve(a, kern)[:n])))
            for name, kern, _ in output_kernels(w, z, spill, n, ts)}


def spill_ok(w: FloatArray, z: FloatArray, spill: SpillBound, a: FloatArray,
             ts: float) -> bool:
    """Whether every bounded output stays within its bound at every tick edge.

    Parameters
    ----------
    w, z : FloatArray
        Natural frequencies (rad/s) and damping ratios of the designed modes.
    spill : SpillBound
        Bounds and coefficients.
    a : FloatArray
        Acceleration per tick, m/s^2.
    ts : float
        Tick length, s.

    Returns
    -------
    bool
    """
    peaks = spill_peaks(w, z, spill, a, ts)
    return all(peaks[name] <= bound * (1 + 1e-12) for name, _, bound in spill.outputs())


def tightest_program(c: FloatArray, A_ub: sparse.csr_array | None, b_ub: FloatArray | None,
                     bounds: FloatArray, outputs: slice
                     ) -> tuple[FloatArray, sparse.csr_array, FloatArray, FloatArray]:
    """The same LP minimizing lambda with |e_k| <= lambda (the bounds' common fraction).

    Parameters
    ----------
    c : FloatArray
        The LP's objective (replaced).
    A_ub, b_ub : sparse array and FloatArray, or None
        Its inequalities.
    bounds : FloatArray
        Its variable bounds (the outputs' are freed).
    outputs : slice
        The output variables' columns.

    Returns
    -------
    (c, A_ub, b_ub, bounds)
        With one more column, lambda (last); ``A_eq`` needs one zero column appended.
    """
    width = bounds.shape[0]
    idx = np.arange(width)[outputs]
    m = idx.size
    r = np.arange(2 * m)
    cols = np.concatenate((idx, idx))
    vals = np.concatenate((np.ones(m), -np.ones(m)))
    rows = sparse.csr_array((np.concatenate((vals, -np.ones(2 * m))),
                             (np.concatenate((r, r)),
                              np.concatenate((cols, np.full(2 * m, width))))),
                            shape=(2 * m, width + 1))
    if A_ub is not None and b_ub is not None:
        A = sparse.vstack([sparse.hstack([A_ub, sparse.csr_array((A_ub.shape[0], 1))]),
                           rows]).tocsr()
        b = np.concatenate((b_ub, np.zeros(2 * m)))
    else:
        A, b = rows, np.zeros(2 * m)
    bd = bounds.copy()
    bd[idx] = [-np.inf, np.inf]
    bd = np.vstack((bd, [0.0, np.inf]))
    cc = np.zeros(width + 1)
    cc[-1] = 1.0
    return cc, A, b, bd
