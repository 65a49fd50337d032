"""A move that brings a swinging load to rest: MSIC steps with the load's motion on the right.

The MSIC of the paper (Eq. 6-7) solves equidistant acceleration steps so that
every mode is at rest at the end of the stage *starting from rest*.  A load that
already swings (after an excitation move whose history is known, say) is the
same linear problem with a right-hand side: the modal state (Eq. 3-4) that the
past command leaves at the end time ``T`` (per unit participation, p = 1, so
that neither the participation factors nor the sensor gains are needed) must be
cancelled by the steps' own contribution.  With ``F`` modes the ``m >= 2F + 2``
steps ``A_k`` of length ``h`` starting at ``t0`` satisfy, for every mode i::

    sum_k A_k [S_i(T - t_k) - S_i(T - t_k - h)] / w_i^2 = -q_i^hist(T)
    sum_k A_k [D_i(T - t_k) - D_i(T - t_k - h)] / w_i   = -q'_i^hist(T)

(the unit-step terms of :mod:`msic.core.modal`), with the end velocity zero
(Eq. 5 with v_f = 0) and the displacement ``distance``.  The step length is
the shortest whole number of drive ticks for which the least-norm solution
(``m`` = 1, 2, 4 or 8 times 2F + 2 steps) keeps ``|A_k| <= a_max`` and
``|v| <= v_max``: the shortest such move on the grid, as the paper's fastest
``tau_a`` is for the stage.  Beyond the square system the least norm spreads
the effort over more steps (the square one reaches v_max at a few long steps).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from msic.core.modal import (
    ModalState,
    check_modes,
    modal_state,
    residual_amplitude,
    step_terms,
)
from msic.core.profile import Profile, steps_profile
from msic.errors import DesignError, check_positive
from msic.types import FloatArray

__all__ = ["CancelMove", "cancel_move", "free_state"]

MAX_COND = 1e10
"""Step lengths whose system is worse conditioned than this are skipped (near-singular
lengths, where the MSIC's Eq. 7 has no solution either)."""
STEP_COUNTS = (1, 2, 4, 8)
"""Steps tried, in multiples of the rows (2F + 2): beyond the square system of the paper the
least-norm solution spreads the effort, which keeps the velocity within v_max."""


@dataclass(frozen=True)
class CancelMove:
    """The steps (a Profile from ``t0``), their length in ticks, and the modal state left."""

    profile: Profile
    ticks_per_step: int
    before: FloatArray
    """Each mode's free-oscillation envelope (p = 1) before the move, at its end time."""
    after: FloatArray
    """The same with the move played (the model's figure: ~1e-12 of ``before``)."""


def _terms(w: FloatArray, z: FloatArray, s: FloatArray) -> tuple[FloatArray, FloatArray]:
    S, D = step_terms(w, z, s)
    return S / w**2, D / w


def free_state(q0: ArrayLike, qd0: ArrayLike, w: ArrayLike, z: ArrayLike,
               s: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Free response of every mode from (q0, q0') after each of ``s`` seconds (no input).

    Parameters
    ----------
    q0, qd0 : array_like
        Modal states (F,), p = 1.
    w, z : array_like
        Frequencies (rad/s), damping ratios (F,).
    s : array_like
        Times since the state, s (may be negative: the past of a free oscillation).

    Returns
    -------
    (q, qdot) : tuple of ndarray
        (len(s), F) each.
    """
    q0, qd0 = np.asarray(q0, float), np.asarray(qd0, float)
    w, z = np.asarray(w, float), np.asarray(z, float)
    wd = w * np.sqrt(1.0 - z**2)
    ss = np.asarray(s, float)[:, None]
    e = np.exp(-z * w * ss)
    c, sn = np.cos(wd * ss), np.sin(wd * ss)
    b = (qd0 + z * w * q0) / wd
    q = e * (q0 * c + b * sn)
    qd = e * ((qd0 + z * w * q0) * c - wd * q0 * sn) - z * w * q
    return q, qd


def _shortest(st: ModalState, w: FloatArray, z: FloatArray, t0: float, rate: float,
              a_max: float, v_max: float, distance: float, max_duration: float,
              m: int, min_duration: float) -> tuple[float, FloatArray, int] | None:
    """The shortest step length (ticks) for ``m`` steps: the least-norm solution of the rows
    (the rest of every mode, end velocity, displacement) within the limits, or None."""
    n_h = np.arange(max(int(np.ceil(min_duration * rate / m - 1e-9)), 1),
                    max(int(max_duration * rate / m), 1) + 1)
    h = n_h / rate                                                   # (C,)
    k = np.arange(m)
    s1 = (m - k)[None, :] * h[:, None]                               # T - t_k, (C, m)
    s0 = s1 - h[:, None]
    q1, d1 = _terms(w[None, :, None], z[None, :, None], s1[:, None, :])
    q0, d0 = _terms(w[None, :, None], z[None, :, None], s0[:, None, :])
    nr = 2 * w.size + 2
    M = np.empty((n_h.size, nr, m))
    M[:, 0:2 * w.size:2] = q1 - q0
    M[:, 1:2 * w.size:2] = (d1 - d0) / w[None, :, None]              # q'/w: rows of one scale
    M[:, -2] = h[:, None]                                            # end velocity
    M[:, -1] = h[:, None] * (s1 - h[:, None] / 2)                    # displacement
    q, qd = free_state(st.q, st.qdot, w, z, t0 - st.t + m * h)     # the load's own, at T
    rhs = np.zeros((n_h.size, nr))
    rhs[:, 0:2 * w.size:2], rhs[:, 1:2 * w.size:2] = -q, -qd / w
    rhs[:, -1] = distance
    # unit rows, so the condition number measures the geometry only; least norm for m > nr
    norm = np.linalg.norm(M, axis=2, keepdims=True)
    Ms, rs = M / norm, rhs / norm[..., 0]
    U, sv, Vt = np.linalg.svd(Ms, full_matrices=False)
    ok = sv[:, -1] > sv[:, 0] / MAX_COND
    if not ok.any():
        return None
    A = np.full((n_h.size, m), np.inf)
    coef = np.einsum("cij,ci->cj", U[ok], rs[ok]) / sv[ok]
    A[ok] = np.einsum("cj,cjk->ck", coef, Vt[ok])
    v = np.cumsum(A * h[:, None], axis=1)
    feasible = ok & (np.max(np.abs(A), axis=1) <= a_max) \
        & (np.max(np.abs(v), axis=1) <= v_max * (1 + 1e-12))
    if not feasible.any():
        return None
    j = int(np.flatnonzero(feasible)[0])
    return float(h[j]), A[j], int(n_h[j])


def cancel_move(history: Profile | ModalState, freqs: ArrayLike, zetas: ArrayLike | None, t0: float,
                rate: float, a_max: float, v_max: float, distance: float = 0.0,
                max_duration: float = 60.0, min_duration: float = 0.0) -> CancelMove:
    """The shortest tick-aligned steps from ``t0`` that leave every mode of ``freqs`` at rest.

    Parameters
    ----------
    history : Profile or ModalState
        Every acceleration the jib had before ``t0`` (at rest from its end on), or the
        modes' state (p = 1) at some time no later than ``t0``, measured.
    freqs, zetas : array_like
        The modes (rad/s) and damping ratios [0].
    t0 : float
        Start of the move, s (on the history's clock, no earlier than its end).
    rate : float
        Drive ticks per second: the step length is a whole number of ticks.
    a_max, v_max : float
        Limits, m/s^2 and m/s.
    distance : float
        Net displacement of the move, m (0: back where it started).
    max_duration : float
        Longest move searched, s.
    min_duration : float
        Shortest move taken, s: a longer one needs smaller steps, which excite the
        modes left out of ``freqs`` less.

    Returns
    -------
    CancelMove

    Raises
    ------
    DesignError
        The jib still moving at ``t0``, or no step length up to ``max_duration`` within the
        limits.
    """
    w, z = check_modes(freqs, zetas)
    for name, value, unit in (("rate", rate, "Hz"), ("a_max", a_max, "m/s^2"),
                              ("v_max", v_max, "m/s"), ("max_duration", max_duration, "s")):
        check_positive(name, value, unit)
    if isinstance(history, ModalState):
        if history.t > t0 + 1e-12:
            raise DesignError("t0", t0, f"at or after the state's time {history.t:.6g} s")
        st = history
    else:
        if t0 < history.t[-1] - 1e-12:
            raise DesignError("t0", t0, f"at or after the history's end {history.t[-1]:.6g} s")
        if abs(history.v_end) > 1e-9 * v_max:
            raise DesignError("history", f"end velocity {history.v_end:.3g} m/s",
                              "a jib at rest when the cancelling move starts")
        st = modal_state(history, w, z, t0)
    r = 2 * w.size + 2
    best: tuple[float, float, FloatArray, int] | None = None       # (T, h, A, ticks)
    for m in STEP_COUNTS:            # more steps than rows: freedom for a shorter move
        found = _shortest(st, w, z, t0, rate, a_max, v_max, distance, max_duration,
                          m * r, min_duration)
        if found is not None and (best is None or found[0] * found[1].size < best[0]):
            best = (found[0] * found[1].size, *found)
    if best is None:
        raise DesignError("max_duration", max_duration,
                          f"long enough for a cancelling move within a_max={a_max:g} m/s^2 and "
                          f"v_max={v_max:g} m/s", "raise it, or the limits")
    _, hj, A, n_hj = best
    prof = steps_profile(A, hj, t0)
    end = t0 + A.size * hj
    q, qd = free_state(st.q, st.qdot, w, z, [end - st.t])
    own = modal_state(prof, w, z, end)             # superposition: the steps from rest
    return CancelMove(prof, n_hj, residual_amplitude(q[0], qd[0], w, z),
                      residual_amplitude(q[0] + own.q, qd[0] + own.qdot, w, z))
