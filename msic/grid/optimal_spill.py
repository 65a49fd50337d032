"""Sloshing and swing at every tick: the optimal digital command's output rows, linear in a_j.

With the per-tick accelerations ``a_j`` held on ``[t_j, t_{j+1})`` each mode of
the crane model's Eq. 1, ``q_i'' + 2 zeta_i w_i q_i' + w_i^2 q_i = p_i u''``, is at
the tick edges ``t_k`` (the paper's Eq. 3-4 summed over the ticks so far, damped;
:mod:`msic.plant.model.simulate` in closed form)::

    q_i(t_k) = -(p_i / w_i^2) Re(g_i G_ik),   g_i = 1 - i zeta_i / beta_i,
    G_ik = sum_{j < k} a_j (E_i^(k - j) - E_i^(k - j - 1)),   E_i = exp(lambda_i T_s)

so ``G_i(k+1) = E_i G_ik + a_k (E_i - 1)``: two real states per mode, kept at every
:data:`STATE_STRIDE`-th tick and the last (the knots, :func:`state_ticks`) and tied by
sparse equality rows, ``G_i(k+L) = E_i^L G_ik + sum_{j<L} a_(k+j) (E_i - 1) E_i^(L-1-j)``
(the LP's size grows as ticks x modes, not ticks^2 as dense convolution rows would; a
state at every tick doubles its rows, triples its columns and makes HiGHS's interior point
2-4 times slower), and the outputs ``eta(t_k) = sum_i eta_i q_i(t_k)``, ``theta(t_k) = sum_i
theta_i q_i(t_k)`` are one more variable per tick and output, bounded by ``+-bound (1 -
SPILL_MARGIN)``: each is the last knot's states carried on to ``t_k`` plus the output's
pulse response to the fewer than ``STATE_STRIDE`` ticks since (exact, the same
feasible set in ``a_j`` as states at every tick).  The check
(:func:`spill_peaks`) is independent of those rows: the per-tick outputs as a
direct convolution of the accelerations with each output's pulse response.

The bound is on the wall: a :class:`WallBound` carries every mode of the crane model
(swing and all its sloshing modes), the designed ones first.  The rows then hold the
outputs of all of them; only the designed modes are brought to rest.  For a stage
(``through_cruise``) the move is the stage, a cruise of any length and the stage negated
(both scaled by ``s <= 1``): a mode not at rest after the stage swings freely through the
cruise with the envelope ``|kappa_i G_in|`` and that free swing adds, at a phase the
cruise length sets, to the deceleration's own response.  Over every phase the wall is at
most ``A + |output_k|``, ``A = sum_i |kappa_i G_in|`` over the undesigned modes, so the
stage's rows bound ``|output_k| + A`` (``A`` by a polygon of :data:`POLYGON_SIDES`
sides inside the circle, conservative): the bound then holds at every tick of the whole
move whatever its cruise.

:func:`tightest_lp` turns a bounded LP into the smallest common fraction of the
bounds any command of that many ticks meets (minimize lambda with
``|output_k| <= lambda bound``): the figure a bound that is too tight is refused
with, and the points of the time-versus-bound curve.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import sparse

from msic.core.modal import mode_poles
from msic.errors import DesignError
from msic.grid.optimal_options import SPILL_MARGIN, SpillBound
from msic.types import FloatArray

__all__ = ["POLYGON_SIDES", "STATE_STRIDE", "WallBound", "bound_modes_of", "free_swing",
           "output_kernels", "spill_ok", "spill_peaks", "spill_rows", "state_ticks",
           "tightest_program"]

POLYGON_SIDES = 32
"""Sides of the polygon bounding an undesigned mode's free swing after a stage (inside the
circle: ``|c| <= u`` holds exactly; ``1 - cos(pi / 32)``, 0.5 %, is what it gives away)."""

STATE_STRIDE = 16
"""Ticks between the knots at which the LP keeps the modal states (:func:`spill_rows`): an
output row holds the ``2 x modes`` states of its knot and at most ``STATE_STRIDE - 1``
taps of the pulse response (16 at 1 kHz: half the rows, a third of the columns and 15 %
fewer nonzeros than a state per tick; 8 to 32 solve alike)."""


def state_ticks(n: int) -> np.ndarray:
    """The knots of :func:`spill_rows`: every ``STATE_STRIDE``-th tick edge and the last.

    Parameters
    ----------
    n : int
        Ticks.

    Returns
    -------
    ndarray of int
        Increasing tick-edge indices in ``1..n``, ending with ``n``.
    """
    return np.unique(np.append(np.arange(STATE_STRIDE, n, STATE_STRIDE), n))


@dataclass(frozen=True)
class WallBound(SpillBound):
    """A :class:`SpillBound` on every mode of the crane model, designed for or not.

    ``p``, ``eta``, ``theta`` hold one entry per mode of the model (the designed modes
    first, in the command's order); ``freqs`` and ``zetas`` are all the modes'.  The
    designed modes (the command's frequencies, the first ``len(w)``) are brought to
    rest; the others are only bounded.
    """

    freqs: tuple[float, ...] = ()
    """rad/s, every mode of the model."""
    zetas: tuple[float, ...] = ()
    guard_eta: tuple[float, ...] | None = None
    """With guard modes (the last entries, beyond the model): the wall's coefficient per
    mode on the model with them (relative to ``p``), bounded as the output ``eta_guard``;
    ``eta`` is 0 on the guard modes."""
    guard_theta: tuple[float, ...] | None = None
    """The swing's, the same way (``theta_guard``)."""
    through_cruise: bool = False
    """A stage: bound ``|output| + A`` (module docstring) so that the bound holds through
    any cruise and the deceleration; False: the rows cover the whole move (or the stage
    alone)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.freqs) != len(self.p) or len(self.zetas) != len(self.p):
            raise DesignError("freqs", list(self.freqs), "a frequency and damping for each "
                              f"of the {len(self.p)} modes of the bound")
        for name, coef in (("guard_eta", self.guard_eta), ("guard_theta", self.guard_theta)):
            if coef is not None and (len(coef) != len(self.p)
                                     or not np.all(np.isfinite(coef))):
                raise DesignError(name, list(coef), f"a finite coefficient for each of the "
                                  f"{len(self.p)} modes of the bound")

    def outputs(self) -> list[tuple[str, FloatArray, float]]:
        """``eta`` and ``theta`` on the model's modes, then on the model with the guard
        modes (``eta_guard``, ``theta_guard``), those with a bound.

        Returns
        -------
        list of (str, FloatArray, float)
        """
        out = super().outputs()
        for name, coef, bound in (("eta_guard", self.guard_eta, self.eta_max),
                                  ("theta_guard", self.guard_theta, self.theta_max)):
            if coef is not None and bound is not None:
                out.append((name, np.asarray(coef, float), float(bound)))
        return out

    @classmethod
    def of_model(cls, model: Any, eta_max: float | None = None,
                 theta_max: float | None = None, guard: Any = None) -> WallBound:
        """The bounds on every mode of a modal model (its freqs, zetas, p, eta_rel, theta).

        With ``guard`` (the same crane with more sloshing modes) the bounds hold on the
        model and on the guard model too: its modes beyond the model are added (bounded,
        never designed), and the guard outputs carry its own coefficients of every mode
        on the model's frequencies (the truncation moves those by ~1e-6 relative).

        Parameters
        ----------
        model : ModalModel
            :mod:`msic.plant.model.slosh_model`'s model with all its modes.
        eta_max, theta_max : float or None
            Bounds, m and rad.
        guard : ModalModel or None
            The model with more sloshing modes than ``model``.

        Returns
        -------
        WallBound

        Raises
        ------
        DesignError
            A guard model with no more modes than ``model``.
        """
        def tup(x: Any) -> tuple[float, ...]:
            return tuple(float(v) for v in np.asarray(x, float))

        if guard is None:
            return cls(tup(model.p), tup(model.eta_rel), tup(model.theta), eta_max,
                       theta_max, freqs=tup(model.freqs), zetas=tup(model.zetas))
        n, k = model.n_modes, guard.n_modes - model.n_modes
        if k < 1:
            raise DesignError("guard", guard.n_modes, f"a model with more than the "
                              f"{n} modes of the bound's")
        p = np.concatenate((model.p, guard.p[n:]))
        zero = np.zeros(k)
        return cls(tup(p), tup(np.concatenate((model.eta_rel, zero))),
                   tup(np.concatenate((model.theta, zero))), eta_max, theta_max,
                   freqs=tup(np.concatenate((model.freqs, guard.freqs[n:]))),
                   zetas=tup(np.concatenate((model.zetas, guard.zetas[n:]))),
                   guard_eta=tup(guard.p * guard.eta_rel / p),
                   guard_theta=tup(guard.p * guard.theta / p))


def bound_modes_of(w: FloatArray, z: FloatArray, spill: SpillBound
                   ) -> tuple[FloatArray, FloatArray]:
    """The modes a bound is on: all of a :class:`WallBound`'s, else the designed ones.

    Parameters
    ----------
    w, z : FloatArray
        The designed modes (rad/s) and damping ratios.
    spill : SpillBound
        The bound.

    Returns
    -------
    (FloatArray, FloatArray)
        Frequencies (rad/s) and damping ratios, the designed modes first.

    Raises
    ------
    DesignError
        A :class:`WallBound` whose lowest modes are not the designed ones.
    """
    if not isinstance(spill, WallBound):
        return w, z
    W, Z = np.asarray(spill.freqs, float), np.asarray(spill.zetas, float)
    nd = np.asarray(w).size
    if nd > W.size or not np.allclose(W[:nd], w, rtol=1e-9) or \
            not np.allclose(Z[:nd], z, rtol=1e-9, atol=1e-12):
        raise DesignError("spill", list(W), f"a bound on a model whose first {nd} modes are "
                          f"the designed ones {list(np.asarray(w, float))}")
    return W, Z


def _coefficients(w: FloatArray, z: FloatArray, spill: SpillBound, coef: FloatArray
                  ) -> np.ndarray:
    """kappa_i = -coef_i p_i g_i / w_i^2: output = sum_i Re(kappa_i G_i)."""
    beta = np.sqrt(1.0 - z**2)
    g = 1.0 - 1j * z / beta
    return -coef * np.asarray(spill.p, float) * g / w**2


def _cruise_modes(spill: SpillBound, nd: int) -> range:
    """The modes whose free swing after a stage the stage's rows add (none but a cruising
    :class:`WallBound`'s undesigned ones)."""
    if isinstance(spill, WallBound) and spill.through_cruise:
        return range(nd, len(spill.p))
    return range(0)


def spill_rows(w: FloatArray, z: FloatArray, spill: SpillBound, n: int, ts: float,
               a_max: float, width: int, rest: bool = False
               ) -> tuple[sparse.csr_array, FloatArray, slice]:
    """The state recursion and output rows of ``n`` ticks, after ``width`` columns.

    Columns: the first ``n`` of the existing ``width`` are the ticks x = a / a_max;
    appended are the states (Re, Im of G / a_max per mode at the knots
    :func:`state_ticks`) and one output variable per bounded output and tick, ``e_k =
    output(t_k) / (bound (1 - SPILL_MARGIN))`` in [-1, 1], each from the last knot and
    the ticks since (module docstring).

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
    nd = np.asarray(w).size
    w, z = bound_modes_of(w, z, spill)
    F = w.size
    lam = mode_poles(w, z)
    d = np.exp(lam * ts) - 1.0
    knots = state_ticks(n)
    K = knots.size
    n_s = 2 * F * K
    outs = spill.outputs()
    n_e = len(outs) * n
    cruise = [i for i in _cruise_modes(spill, nd)
              if any(coef[i] != 0.0 for _, coef, _ in outs)]
    nu, P = len(cruise), POLYGON_SIDES
    n_new = n_s + n_e + (nu * (1 + P) + 2 * n_e if nu else 0)
    n_rows = n_s + n_e + (nu * P + 2 * n_e if nu else 0)
    k = np.arange(n)
    blocks_r, blocks_c, blocks_v = [], [], []

    def add(r: np.ndarray, c: np.ndarray, v: np.ndarray | float) -> None:
        blocks_r.append(r)
        blocks_c.append(c)
        blocks_v.append(np.broadcast_to(np.asarray(v, float), r.shape))

    # the states at the knots: G(t_q) = E^L G(t_p) + sum_{t_p <= j < t_q} a_j d E^(t_q - 1 - j),
    # t_p the knot before (0: at rest), L = t_q - t_p
    q = np.arange(K)
    span = np.diff(knots, prepend=0)
    qj = np.repeat(q, span)                         # the knot each tick's a_j is summed into
    lag = knots[qj] - 1 - k
    for i in range(F):                      # a loop over modes only; ticks are vectorized
        re_row, im_row = 2 * i * K + q, (2 * i + 1) * K + q
        re_col, im_col = width + re_row, width + im_row
        add(re_row, re_col, 1.0)
        add(im_row, im_col, 1.0)
        tap = d[i] * np.exp(lam[i] * ts * lag)
        add(2 * i * K + qj, k, -tap.real)
        add((2 * i + 1) * K + qj, k, -tap.imag)
        EL = np.exp(lam[i] * ts * span[1:])
        # G_q - E^L G_(q-1): Re -(c Re - s Im), Im -(s Re + c Im)
        add(re_row[1:], re_col[:-1], -EL.real)
        add(re_row[1:], im_col[:-1], EL.imag)
        add(im_row[1:], re_col[:-1], -EL.imag)
        add(im_row[1:], im_col[:-1], -EL.real)
    # the output at t_(k+1) from the last knot t_b <= t_(k+1) and the r = k + 1 - b ticks
    # since: sum_i Re(kappa_i E_i^r G_i(t_b)) + sum_{b <= j <= k} h(k + 1 - j) a_j, h the
    # output's pulse response (output_kernels)
    t = k + 1
    base = np.where(t == n, n, t // STATE_STRIDE * STATE_STRIDE)
    r = t - base
    has = base > 0
    qb = np.searchsorted(knots, base[has])
    tj = np.repeat(k, r)                            # (output tick, tick j) pairs, j >= b
    jj = np.repeat(base, r) + np.arange(r.sum()) - np.repeat(np.cumsum(r) - r, r)
    Er = np.exp(lam[:, None] * (ts * r[has])[None, :])
    Eh = np.exp(lam[:, None] * (ts * np.arange(STATE_STRIDE))[None, :]) * d[:, None]
    kaps = []
    for o, (_, coef, bound) in enumerate(outs):
        kap = _coefficients(w, z, spill, coef) * a_max / (bound * (1.0 - SPILL_MARGIN))
        kaps.append(kap)
        row = n_s + o * n + k
        ke = kap[:, None] * Er
        for i in np.flatnonzero(kap):          # a mode not in this output has no entries
            add(row[has], width + 2 * i * K + qb, ke[i].real)
            add(row[has], width + (2 * i + 1) * K + qb, -ke[i].imag)
        h = (kap[:, None] * Eh).real.sum(axis=0)    # h(s) at s - 1 = 0 .. STATE_STRIDE - 1
        add(n_s + o * n + tj, jj, h[tj - jj])
        add(row, width + row, -1.0)
    bounds = np.vstack((np.tile([-np.inf, np.inf], (n_s, 1)),
                        np.tile([-1.0, 1.0], (n_e, 1))))
    outputs = slice(width + n_s, width + n_s + n_e)
    if nu:
        # u_j >= rho_j |c_j|, c_j the undesigned mode's free swing after the stage in the
        # first output with it (rho_j: O(1) units): the polygon's rows
        # Re(rho c e^(-i th_p)) - u cos(pi / P) + s_p = 0, s_p >= 0
        u0, s0 = width + n_s + n_e, width + n_s + n_e + nu
        r0 = n_s + n_e
        th = 2 * np.pi * np.arange(P) / P
        rho = np.array([max(abs(kap[i]) for kap in kaps) for i in cruise])
        for j, i in enumerate(cruise):
            m = max((kap[i] for kap in kaps), key=abs) / rho[j]     # |m| = 1
            rows = r0 + j * P + np.arange(P)
            gr, gi = width + 2 * i * K + K - 1, width + (2 * i + 1) * K + K - 1
            # Re(rho m G e^(-i th)) = Gr Re(rho m e^(-i th)) - Gi Im(rho m e^(-i th)): u_j is
            # rho_j |G_j| (A's alpha_j = |kap_j| / rho_j undoes it; without rho here A was
            # over-stated 1 / rho_j times, 5-60x on the default crane: tables longer than
            # the bound needs)
            me = rho[j] * m * np.exp(-1j * th)
            add(rows, np.full(P, gr), me.real)
            add(rows, np.full(P, gi), -me.imag)
            add(rows, np.full(P, u0 + j), -np.cos(np.pi / P))
            add(rows, s0 + j * P + np.arange(P), 1.0)
        # f = e + A, g = e - A with A = sum_j |kap_j| / rho_j u_j: the outputs bounded
        f0, fr0 = width + n_s + n_e + nu * (1 + P), r0 + nu * P
        for o, kap in enumerate(kaps):
            alpha = np.array([abs(kap[i]) for i in cruise]) / rho
            for sign, blk in ((1.0, 2 * o), (-1.0, 2 * o + 1)):
                rows = fr0 + blk * n + k
                add(rows, f0 + blk * n + k, 1.0)
                add(rows, width + n_s + o * n + k, -1.0)
                for j in range(nu):
                    add(rows, np.full(n, u0 + j), -sign * alpha[j])
        bounds[n_s:] = [-np.inf, np.inf]         # e free: f and g carry the bound
        bounds = np.vstack((bounds, np.tile([0.0, np.inf], (nu * (1 + P), 1)),
                            np.tile([-1.0, 1.0], (2 * n_e, 1))))
        outputs = slice(f0, f0 + 2 * n_e)
    vals = np.concatenate(blocks_v)
    nz = vals != 0.0                   # e.g. Im(kappa E^0) of an undamped mode at a knot
    rows = sparse.csr_array((vals[nz], (np.concatenate(blocks_r)[nz],
                                        np.concatenate(blocks_c)[nz])),
                            shape=(n_rows, width + n_new))
    if rest:
        bounds[K - 1: 2 * nd * K: K] = 0.0        # the designed modes at rest
    return rows, bounds, outputs


def output_kernels(w: FloatArray, z: FloatArray, spill: SpillBound, n: int, ts: float
                   ) -> list[tuple[str, FloatArray, float]]:
    """Each bounded output's response at t_m to a unit pulse on the first tick, m = 1..n.

    Parameters
    ----------
    w, z : FloatArray
        Natural frequencies (rad/s) and damping ratios of the designed modes (a
        :class:`WallBound`: of every mode it carries).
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
    w, z = bound_modes_of(w, z, spill)
    lam = mode_poles(w, z)
    m = np.arange(n + 1, dtype=float)
    Em = np.exp(lam[:, None] * (ts * m[None, :]))
    P = Em[:, 1:] - Em[:, :-1]                      # E^m - E^(m-1), m = 1..n
    out = []
    for name, coef, bound in spill.outputs():
        kap = _coefficients(w, z, spill, coef)
        out.append((name, (kap[:, None] * P).real.sum(axis=0), bound))
    return out


def free_swing(w: FloatArray, z: FloatArray, spill: SpillBound, a: FloatArray, ts: float
               ) -> dict[str, float]:
    """Per bounded output, ``A``: the undesigned modes' free swing after a stage (module
    docstring), what a cruise of any length adds to the deceleration's outputs.

    Parameters
    ----------
    w, z : FloatArray
        The designed modes (rad/s) and damping ratios.
    spill : SpillBound
        Bounds and coefficients (0 for every output unless a cruising :class:`WallBound`).
    a : FloatArray
        Acceleration per tick of the stage, m/s^2.
    ts : float
        Tick length, s.

    Returns
    -------
    dict of str to float
        ``sum_i |kappa_i G_in|`` over the undesigned modes, m or rad.
    """
    nd = np.asarray(w).size
    modes = list(_cruise_modes(spill, nd))
    if not modes:
        return {name: 0.0 for name, _, _ in spill.outputs()}
    W, Z = bound_modes_of(w, z, spill)
    n = a.size
    lam = mode_poles(W, Z)
    m = (n - np.arange(n + 1)).astype(float)                  # E^(n - j), j = 0..n
    Em = np.exp(lam[:, None] * (ts * m[None, :]))
    G = (Em[:, :-1] - Em[:, 1:]) @ np.asarray(a, float)        # sum_j a_j (E^(n-j) - E^(n-j-1))
    return {name: float(np.sum(np.abs(_coefficients(W, Z, spill, coef) * G)[modes]))
            for name, coef, _ in spill.outputs()}


def spill_peaks(w: FloatArray, z: FloatArray, spill: SpillBound, a: FloatArray, ts: float
                ) -> dict[str, float]:
    """Largest |output| over the tick edges t_1..t_n of per-tick accelerations ``a``.

    A direct convolution with each output's pulse response (:func:`output_kernels`),
    independent of the LP's state rows; on every mode of a :class:`WallBound`, and for a
    stage through a cruise (``through_cruise``) plus :func:`free_swing`: the largest
    |output| the move of this stage can reach, whatever its cruise.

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
    extra = free_swing(w, z, spill, a, ts)
    return {name: float(np.max(np.abs(np.convolve(a, kern)[:n]))) + extra[name]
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
