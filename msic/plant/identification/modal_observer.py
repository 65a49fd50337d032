"""The modes' state, per unit participation, from what the sensors read.

A move that cancels a swinging load (:func:`msic.core.cancel.cancel_move`) needs
each mode's state (q, q') in the units the move acts on (p = 1: Eq. 3-4's q per
unit participation), but a sensor reads ``y_s = sum_i g_si q_i`` with gains
``g_si = c_si p_i`` nobody told us.  Two linear least squares recover it:

1. :func:`sensor_gains`: the axis' history from rest is known, so every mode's
   p = 1 response to it is (Eq. 3-4), and a record of the sensors over the
   excitation and after it gives each gain by regression.  The record must
   include the move itself: the residual alone is a small difference of the
   large responses to each acceleration step (the TORB's is ~7 % of them), so a
   frequency error of 0.04 % moves it by ~10 %, where the response during the
   move moves by as little as the frequency;
2. :func:`observe_state`: any later window of free response, with those gains,
   gives the state at the window's end by one joint regression of all signals
   (each weighted by its noise), the shared unknowns being (q_i, q'_i).

Predicting the state from the history alone instead would carry the frequency
error as a phase error growing with the time since the excitation (the time a
master spends identifying and designing, seconds to minutes); the window
bounds it by the window's own length.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from msic.core.cancel import free_state
from msic.core.modal import ModalState
from msic.core.profile import Profile
from msic.errors import DesignError
from msic.plant.model.simulate import modal_response
from msic.types import FloatArray

__all__ = ["observe_state", "sensor_gains"]


def sensor_gains(t: ArrayLike, y: ArrayLike, history: Profile, freqs: ArrayLike,
                 zetas: ArrayLike) -> FloatArray:
    """Each signal's gain on each mode's q (p = 1), from a record of the response to
    ``history``.

    Parameters
    ----------
    t : array_like
        Sample times (n,), s, on the clock of ``history`` (from its start: the move's
        response carries the gains best).
    y : array_like
        Signals (S, n).
    history : Profile
        Every acceleration the axis had, from rest.
    freqs, zetas : array_like
        The modes (rad/s) and damping ratios.

    Returns
    -------
    ndarray
        (S, F) gains.

    Raises
    ------
    DesignError
        Fewer samples than unknowns.
    """
    tt = np.asarray(t, dtype=float)
    yy = np.atleast_2d(np.asarray(y, dtype=float))
    w = np.asarray(freqs, dtype=float)
    F = w.size
    if tt.size < F + 2:
        raise DesignError("record", f"{tt.size} samples", f"at least {F + 2} for {F} modes")
    q, _ = modal_response(history, w, zetas, np.ones(F), tt)          # (F, n)
    B = np.hstack([q.T, np.ones((tt.size, 1))])
    coef, *_ = np.linalg.lstsq(B, yy.T, rcond=None)
    return coef[:F].T.copy()


def observe_state(t: ArrayLike, y: ArrayLike, gains: ArrayLike, freqs: ArrayLike,
                  zetas: ArrayLike, weights: ArrayLike | None = None) -> ModalState:
    """The p = 1 state of every mode at ``t[-1]`` from a window of free response.

    Parameters
    ----------
    t : array_like
        Sample times (n,), s.
    y : array_like
        Signals (S, n).
    gains : array_like
        (S, F), from :func:`sensor_gains`.
    freqs, zetas : array_like
        The modes (rad/s) and damping ratios.
    weights : array_like, optional
        Per signal, 1 / its noise std [1].

    Returns
    -------
    ModalState
        At ``t[-1]``.

    Raises
    ------
    DesignError
        Fewer samples than unknowns, or a mode no signal sees.
    """
    tt = np.asarray(t, dtype=float)
    yy = np.atleast_2d(np.asarray(y, dtype=float))
    G = np.atleast_2d(np.asarray(gains, dtype=float))
    w = np.asarray(freqs, dtype=float)
    z = np.broadcast_to(np.asarray(zetas, dtype=float), w.shape)
    S, F = G.shape
    wt = np.ones(S) if weights is None else np.asarray(weights, dtype=float)
    if tt.size < 2 * F + 2:
        raise DesignError("window", f"{tt.size} samples", f"at least {2 * F + 2} for {F} modes")
    if np.any(np.max(np.abs(G * wt[:, None]), axis=0) == 0):
        raise DesignError("gains", G.tolist(), "every mode seen by some signal")
    s = tt - tt[-1]
    f_q, _ = free_state(np.ones(F), np.zeros(F), w, z, s)     # q(t) from (1, 0) at t[-1]
    f_d, _ = free_state(np.zeros(F), np.ones(F), w, z, s)     # q(t) from (0, 1)
    rows = []
    for k in range(S):                 # a handful of signals: each block is vectorized
        off = np.zeros((tt.size, S))
        off[:, k] = 1.0
        rows.append(wt[k] * np.hstack([f_q * G[k], f_d * G[k], off]))
    A = np.vstack(rows)
    b = np.concatenate([wt[k] * yy[k] for k in range(S)])
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    return ModalState(float(tt[-1]), w, np.asarray(z, dtype=float), x[:F], x[F:2 * F])
