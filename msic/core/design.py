"""The MSIC designer: step amplitudes from one linear solve (Eq. 6-7, 12-13).

Vocabulary, after the paper (Alshaya et al., "Robust multi-steps input command
for liquid sloshing control"):

- ``freqs`` (w_i): the modelled natural frequencies in rad/s; ``zetas``
  their modal damping ratios (the paper takes zeta = 0).
- steps: ``m`` equidistant acceleration levels ``A_k`` (Eq. 2), each
  ``dtau = tau_a / m`` long, starting at ``tau_k = (k - 1) dtau``.
- ``tau_a``: the length of the acceleration stage; ``v_f``: the velocity it
  reaches (Eq. 5); ``a_max``: the actuator's acceleration limit, |A_k| <= a_max.
- MSIC-ZV: ``m = 2N + 1``; rows ``S`` and ``D`` per mode (Eq. 7a, 7b) set
  q_i(tau_a) = q_i'(tau_a) = 0, one row sets the end velocity (Eq. 7c).
- MSIC-ZVD: two more rows per chosen mode, the frequency derivatives of the
  same conditions (Eq. 12-13): ``m = 2N + 1 + 2K`` (K = N gives 4N + 1).
- MSIC-EI: extra "virtual" design frequencies (section 4.4.2), each adding
  a ZV pair of rows; see :func:`msic.core.robust.ei_frequencies`.

The unknowns are Eq. 6's ``c = (A_1, A_2 - A_1, ..., A_m - A_{m-1})``.  Rows are
dimensionless (see :mod:`msic.core.modal`), so the condition number of ``M`` is a
fair measure of how much of double precision a design keeps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from msic.core.modal import RESIDUAL_LIMIT, check_modes, residual_amplitude
from msic.core.profile import Profile, steps_profile
from msic.errors import DesignError, IllConditionedError, check_positive
from msic.types import FloatArray

__all__ = [
    "COND_LIMIT", "DesignModes", "GAIN_LIMIT", "MAX_STEPS", "StepCommand", "TAU_A_MAX",
    "amplitudes_batch", "design_modes", "design_steps", "system_matrix",
]

MAX_STEPS = 49
"""Beyond this many steps the equidistant system loses too much precision to trust."""

COND_LIMIT = 1e12
"""A scaled condition number above this is refused as ill-conditioned."""

GAIN_LIMIT = 1e3
"""Refuse steps whose sum |A_k| dtau exceeds this many times v_f: the end velocity
would be what is left after cancelling 1e3 times itself, and double precision
no longer pins it (or the distance) to 1e-12."""


@dataclass(frozen=True)
class DesignModes:
    """What the linear system is built from: frequencies, damping, ZVD choices.

    ``freqs[:n_modes]`` are the system's modes; any after them are EI's
    virtual frequencies.  ``zvd`` marks the frequencies with derivative rows.
    """

    freqs: FloatArray
    zetas: FloatArray
    zvd: NDArray[np.bool_]
    n_modes: int

    @cached_property
    def m(self) -> int:
        """Number of steps: 2 per frequency, 2 per ZVD frequency, 1 for the velocity."""
        return 2 * self.freqs.size + 2 * int(self.zvd.sum()) + 1


def design_modes(freqs: ArrayLike, zetas: ArrayLike | None = None,
                 zvd_modes: ArrayLike | str | None = None,
                 virtual: ArrayLike | None = None) -> DesignModes:
    """Validate and assemble the design frequencies.

    ``zvd_modes``: None (plain ZV), ``"all"``, or 1-based indices into the
    modes (then the virtual frequencies, if any).  ``virtual``: EI's extra
    frequencies, damped like the mode nearest to each.

    Parameters
    ----------
    freqs : array_like
        The modes' natural frequencies w_i, rad/s.
    zetas : array_like, optional
        Their damping ratios: one, or one per mode [0].
    zvd_modes : array_like or "all", optional
        Frequencies given derivative rows (Eq. 12-13).
    virtual : array_like, optional
        EI's virtual frequencies, rad/s.

    Returns
    -------
    DesignModes

    Raises
    ------
    DesignError
        Frequencies or damping out of range, bad ZVD indices, or more than
        ``MAX_STEPS`` steps.
    """
    w, z = check_modes(freqs, zetas)
    n_modes = w.size
    if virtual is not None and np.size(virtual):
        wv = np.atleast_1d(np.asarray(virtual, dtype=float))
        nearest = np.argmin(np.abs(wv[:, None] - w[None, :]), axis=1)
        w, z = check_modes(np.concatenate((w, wv)), np.concatenate((z, z[nearest])),
                           name="freqs+virtual")
    zvd = np.zeros(w.size, dtype=bool)
    if isinstance(zvd_modes, str):
        if zvd_modes != "all":
            raise DesignError("zvd_modes", zvd_modes, "'all' or 1-based mode indices")
        zvd[:] = True
    elif zvd_modes is not None:
        idx = np.atleast_1d(np.asarray(zvd_modes))
        if idx.size and (not np.issubdtype(idx.dtype, np.integer) or idx.min() < 1
                         or idx.max() > w.size):
            raise DesignError("zvd_modes", list(np.atleast_1d(zvd_modes)),
                              f"1-based indices between 1 and {w.size}")
        if np.unique(idx).size != idx.size:
            raise DesignError("zvd_modes", list(idx), "each mode at most once")
        zvd[idx - 1] = True
    dm = DesignModes(w, z, zvd, n_modes)
    if dm.m > MAX_STEPS:
        raise DesignError("freqs", f"{w.size} frequencies, {int(zvd.sum())} ZVD",
                          f"at most {MAX_STEPS} steps (this needs {dm.m}): "
                          "an equidistant system that large cannot be solved reliably")
    return dm


def system_matrix(dm: DesignModes, tau_a: ArrayLike) -> FloatArray:
    """Eq. 7 / Eq. 13's ``M`` for one or many ``tau_a`` (shape (..., m, m)).

    Row order per frequency i: S, D (Eq. 7a, 7b), then for ZVD frequencies
    dS, dD (Eq. 13's third and fourth rows, scaled by w); last row Eq. 7c / m.
    The terms are those of :func:`msic.core.modal.step_terms` (all ``s >= 0`` here),
    computed from one complex exponential per entry.

    Parameters
    ----------
    dm : DesignModes
    tau_a : array_like
        Stage length(s), s.

    Returns
    -------
    ndarray
        ``M``, shape ``(*tau_a.shape, m, m)``.
    """
    taus = np.asarray(tau_a, dtype=float)
    m = dm.m
    k = np.arange(m)
    s = (taus[..., None] * (1.0 - k / m))[..., None, :]      # tau_a - tau_k, (..., 1, m)
    z = dm.zetas[:, None]
    beta = np.sqrt(1.0 - z**2)
    mu = -z + 1j * beta
    ws = dm.freqs[:, None] * s                              # (..., F, m)
    E = np.exp(mu * ws)
    nf, nz = dm.freqs.size, int(dm.zvd.sum())
    M = np.empty((*taus.shape, m, m))
    M[..., 0:2 * nf:2, :] = 1.0 - E.real - (z / beta) * E.imag
    M[..., 1:2 * nf:2, :] = E.imag / beta
    if nz:
        dE = (mu * ws * E)[..., dm.zvd, :]
        zz, bb = z[dm.zvd], beta[dm.zvd]
        M[..., 2 * nf:2 * (nf + nz):2, :] = -(dE.real + zz / bb * dE.imag)
        M[..., 2 * nf + 1:2 * (nf + nz):2, :] = dE.imag / bb
    M[..., -1, :] = (m - k) / m
    return M


def _rhs(m: int, v_f: float, tau_a: ArrayLike) -> FloatArray:
    taus = np.asarray(tau_a, dtype=float)
    b = np.zeros((*taus.shape, m))
    b[..., -1] = v_f / taus          # Eq. 6's v_f / dtau, with the last row divided by m
    return b


def amplitudes_batch(dm: DesignModes, taus: ArrayLike, v_f: float = 1.0) -> FloatArray:
    """Step amplitudes ``A_k`` for many ``tau_a`` at once (rows of NaN where singular).

    For scans only: a single design goes through :func:`design_steps`, which checks.

    Parameters
    ----------
    dm : DesignModes
    taus : array_like
        Stage lengths tau_a, s.
    v_f : float
        End velocity, m/s.

    Returns
    -------
    ndarray
        ``A_k`` per ``tau_a``, shape ``(len(taus), m)``, m/s^2.
    """
    taus = np.atleast_1d(np.asarray(taus, dtype=float))
    M = system_matrix(dm, taus)
    b = _rhs(dm.m, v_f, taus)
    try:
        c = np.linalg.solve(M, b[..., None])[..., 0]
    except np.linalg.LinAlgError:
        c = np.full(b.shape, np.nan)
        for i in range(taus.size):
            try:
                c[i] = np.linalg.solve(M[i], b[i])
            except np.linalg.LinAlgError:
                pass
    return np.cumsum(c, axis=-1)


@dataclass(frozen=True)
class StepCommand:
    """An acceleration stage of ``m`` equidistant steps (Eq. 2), rest to ``v_f``."""

    amplitudes: FloatArray
    tau_a: float
    v_f: float
    modes: DesignModes
    cond: float

    @property
    def m(self) -> int:
        return int(self.amplitudes.size)

    @property
    def dtau(self) -> float:
        return self.tau_a / self.m

    @property
    def step_times(self) -> FloatArray:
        """tau_k = (k - 1) dtau, k = 1..m."""
        return self.dtau * np.arange(self.m)

    @cached_property
    def profile(self) -> Profile:
        return steps_profile(self.amplitudes, self.dtau)

    @property
    def s_a(self) -> float:
        """Distance covered during the stage, Eq. 8 (the exact double integral)."""
        return self.profile.x_end

    @property
    def a_peak(self) -> float:
        return float(np.max(np.abs(self.amplitudes)))

    @property
    def binding_step(self) -> int:
        """1-based index of the step with the largest |A_k|."""
        return int(np.argmax(np.abs(self.amplitudes))) + 1

    def scaled(self, v: float) -> StepCommand:
        """The same stage reaching ``v`` instead (Eq. 6 is linear in b)."""
        return StepCommand(self.amplitudes * (v / self.v_f), self.tau_a, v, self.modes, self.cond)


TAU_A_MAX = 1e6
"""Longest acceleration stage designed, s (11.6 days)."""


def design_steps(freqs: ArrayLike | DesignModes, tau_a: float, v_f: float,
                 zetas: ArrayLike | None = None, zvd_modes: ArrayLike | str | None = None,
                 virtual: ArrayLike | None = None) -> StepCommand:
    """Solve Eq. 6 for the MSIC at this ``tau_a`` reaching ``v_f``.

    Raises :class:`IllConditionedError` where ``M`` is singular or too
    ill-conditioned to give a command that is zero-vibration to 1e-9.

    Parameters
    ----------
    freqs : array_like or DesignModes
        Natural frequencies w_i (rad/s), or modes already assembled.
    tau_a : float
        Stage length, s.
    v_f : float
        Velocity reached at tau_a, m/s.
    zetas, zvd_modes, virtual
        As for :func:`design_modes` (ignored with a DesignModes).

    Returns
    -------
    StepCommand

    Raises
    ------
    InputError
        ``tau_a`` or ``v_f`` not positive.
    DesignError
        ``tau_a`` beyond ``TAU_A_MAX``; :class:`IllConditionedError` as above.
    """
    dm = freqs if isinstance(freqs, DesignModes) else design_modes(freqs, zetas, zvd_modes,
                                                                      virtual)
    tau_a = check_positive("tau_a", tau_a, "s")
    if tau_a > TAU_A_MAX:      # steps of 1e300 s: their amplitudes underflow to zero
        raise DesignError("tau_a", tau_a, f"an acceleration stage up to {TAU_A_MAX:g} s")
    v_f = check_positive("v_f", v_f, "m/s")
    M = system_matrix(dm, tau_a)
    sv = np.linalg.svd(M, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    if not np.isfinite(cond) or cond > COND_LIMIT:
        raise IllConditionedError(
            "tau_a", tau_a, "a command length where the step system is solvable",
            _neighbourhood_hint(dm, tau_a, cond))
    b = _rhs(dm.m, v_f, tau_a)
    c = np.linalg.solve(M, b)
    c += np.linalg.solve(M, b - M @ c)      # one step of iterative refinement
    amps = np.cumsum(c)
    cmd = StepCommand(amps, tau_a, v_f, dm, cond)
    # what the solve left: rows 2i, 2i+1 are w^2 q_i and w q_i' at tau_a (msic.core.modal), the
    # last the end velocity; refuse rather than return a command that is not at rest
    r = M @ c - b
    nf = dm.freqs.size
    q, qd = r[0:2 * nf:2] / dm.freqs**2, r[1:2 * nf:2] / dm.freqs
    worst = float(np.max(residual_amplitude(q, qd, dm.freqs, dm.zetas) * dm.freqs / v_f))
    v_err = abs(math.fsum(amps) * cmd.dtau - v_f) / v_f
    gain = float(np.sum(np.abs(amps))) * cmd.dtau / v_f
    if gain > GAIN_LIMIT:
        raise IllConditionedError(
            "tau_a", tau_a, "a command length whose steps do not cancel each other",
            f"the steps sum to {gain:.3g} times v_f in absolute value (limit {GAIN_LIMIT:g}): "
            "a longer tau_a is needed; " + _neighbourhood_hint(dm, tau_a, cond))
    if not (worst <= RESIDUAL_LIMIT and v_err <= 1e-12):
        raise IllConditionedError(
            "tau_a", tau_a, "a command length where the step system is solvable",
            f"solved residual {worst:.1e} of v_f/w, velocity error {v_err:.1e}; "
            + _neighbourhood_hint(dm, tau_a, cond))
    return cmd


def _neighbourhood_hint(dm: DesignModes, tau_a: float, cond: float) -> str:
    """Where nearby the system is well-conditioned, for the error message."""
    taus = tau_a * np.linspace(0.8, 1.25, 91)
    conds = np.linalg.cond(system_matrix(dm, taus))
    good = taus[np.isfinite(conds) & (conds < COND_LIMIT * 1e-3)]
    where = (f"try tau_a in [{good.min():.4g}, {good.max():.4g}] s, away from {tau_a:.4g} s"
             if good.size else "no well-conditioned tau_a within -20 %..+25 %: "
             "fewer or more widely spaced frequencies are needed")
    return f"condition number {cond:.2e}; {where}"
