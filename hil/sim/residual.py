"""Residual swing and sloshing: one definition for the sensor frames and the prediction.

The axis follows the streamed targets x_k (counts).  Over the tick ending at
cycle k it has the constant acceleration the targets imply,
``A_k = (x_k - 2 x_{k-1} + x_{k-2}) / (T^2 counts_per_m)`` (the targets before
the stream are the start position): the velocity over a tick is then exactly
``(x_k - x_{k-1}) / T`` and the axis comes to rest at the last target.  The
drive steps the crane with these A_k; the prediction here feeds the same
piecewise-constant acceleration to the crane simulator's closed form.

Residual = max |y(t_k)| (y: the swing angle theta in rad, the wall elevation
eta in m) over the settle window k = K+1 .. K+S: the samples
after the last move tick K, when the axis is at rest and the crane swings
freely.  Measured and predicted use the same ticks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from msic.core.profile import Profile
from msic.types import FloatArray, IntArray
from msic_hil.sim.plant_stepper import ModalPlant

__all__ = ["Residual", "axis_accel", "axis_profile", "predict_residual", "predicted_outputs",
           "profile_residual", "settle_window"]


def axis_accel(counts: ArrayLike, counts_per_m: float, rate: float) -> FloatArray:
    """A_k (m/s^2) on [t_{k-1}, t_k), k = 0..N-1, from the targets (rest before k = 0).

    Parameters
    ----------
    counts : array_like
        Targets x_k, counts.
    counts_per_m : float
        Position scale.
    rate : float
        Ticks per second.

    Returns
    -------
    FloatArray
        The acceleration of each tick.
    """
    x = np.asarray(counts, dtype=float)
    padded = np.concatenate(([x[0], x[0]], x))
    return np.diff(padded, 2) * (rate * rate / counts_per_m)


def axis_profile(counts: ArrayLike, counts_per_m: float, rate: float) -> Profile:
    """The axis' motion as a Profile with tick k's interval [(k-1)/rate, k/rate).

    Parameters
    ----------
    counts : array_like
        Targets x_k, counts.
    counts_per_m : float
        Position scale.
    rate : float
        Ticks per second.

    Returns
    -------
    Profile
        Piecewise-constant acceleration from rest at ``counts[0]``.
    """
    a = axis_accel(counts, counts_per_m, rate)
    t = (np.arange(a.size + 1) - 1.0) / rate
    return Profile(t, a, 0.0, float(np.asarray(counts)[0]) / counts_per_m)


def predicted_outputs(plant: ModalPlant, counts: ArrayLike, counts_per_m: float, rate: float,
                      ticks: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Closed-form swing angle and wall elevation at ``ticks`` (times k / rate).

    Parameters
    ----------
    plant : ModalPlant
        The crane.
    counts : array_like
        Targets x_k, counts.
    counts_per_m, rate : float
        Position scale, ticks per second.
    ticks : array_like
        The ticks sampled.

    Returns
    -------
    tuple of FloatArray
        theta (rad) and eta (m) at ``ticks``.
    """
    from msic.plant.model.simulate import modal_response  # the crane model's scipy: not at import

    prof = axis_profile(counts, counts_per_m, rate)
    t = np.asarray(ticks, dtype=float) / rate
    q, qd = modal_response(prof, plant.freqs, plant.zetas, plant.p, t)
    theta = plant.c_theta @ q + plant.d_theta @ qd
    eta = plant.c_eta @ q + plant.d_eta @ qd
    return theta, eta


@dataclass(frozen=True)
class Residual:
    """Residual swing theta (rad) and sloshing eta (m): maxima over ``samples`` ticks."""

    theta: float
    eta: float
    samples: int

    @staticmethod
    def of(theta: ArrayLike, eta: ArrayLike) -> Residual:
        """The maxima of |theta| and |eta| (NaN, 0 samples, when empty)."""
        th, et = np.asarray(theta, float), np.asarray(eta, float)
        if th.size == 0:
            return Residual(float("nan"), float("nan"), 0)
        return Residual(float(np.max(np.abs(th))), float(np.max(np.abs(et))), int(th.size))


def settle_window(last_move_tick: int, settle_ticks: int) -> IntArray:
    """Ticks K+1 .. K+S, where the residual is measured (K: the last move tick).

    Parameters
    ----------
    last_move_tick : int
        K, the last tick of the move.
    settle_ticks : int
        S, the number of ticks measured.

    Returns
    -------
    ndarray of int64
        The S tick numbers.
    """
    return np.arange(last_move_tick + 1, last_move_tick + 1 + settle_ticks, dtype=np.int64)


def predict_residual(plant: ModalPlant, move_counts: ArrayLike, counts_per_m: float,
                     rate: float, settle_ticks: int) -> Residual:
    """The residual a drive following ``move_counts`` (then holding) should report.

    Parameters
    ----------
    plant : ModalPlant
        The crane.
    move_counts : array_like
        Targets of the move, counts (the last one held).
    counts_per_m, rate : float
        Position scale, ticks per second.
    settle_ticks : int
        S, the settle window.

    Returns
    -------
    Residual
        max |theta| and max |eta| over the window.
    """
    x = np.asarray(move_counts)
    window = settle_window(x.size - 1, settle_ticks)
    held = np.concatenate((x, np.full(settle_ticks, x[-1])))
    theta, eta = predicted_outputs(plant, held, counts_per_m, rate, window)
    return Residual.of(theta, eta)


def profile_residual(plant: ModalPlant, profile: Profile, rate: float, last_move_tick: int,
                     settle_ticks: int) -> Residual:
    """The same window's residual for an ideal profile (e.g. the table's own tick-held
    acceleration, before its positions were rounded to counts).

    Parameters
    ----------
    plant : ModalPlant
        The crane.
    profile : Profile
        The motion.
    rate : float
        Ticks per second.
    last_move_tick, settle_ticks : int
        K and S.

    Returns
    -------
    Residual
        max |theta| and max |eta| over the window.
    """
    from msic.plant.model.simulate import modal_response  # the crane model's scipy: not at import

    t = settle_window(last_move_tick, settle_ticks) / rate
    q, qd = modal_response(profile, plant.freqs, plant.zetas, plant.p, t)
    return Residual.of(plant.c_theta @ q + plant.d_theta @ qd, plant.c_eta @ q + plant.d_eta @ qd)
