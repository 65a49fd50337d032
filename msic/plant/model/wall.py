"""The wall and the swing on every mode of the crane model: what spills, what swings into things.

A command is designed from some modes; the load has them all.  For a command as the drive
plays it (one acceleration per tick, :func:`msic.grid.playback.sampled_profile`), on every
mode of a :class:`~msic.plant.model.slosh_model.ModalModel` (swing and all its sloshing modes,
designed for or not):

- the *peak* during the move: the largest |eta| (the wall elevation relative to the
  container, the paper's eta) and |theta| at the drive's ticks 0..K, K the move's last;
- the *residual*: the largest |eta| and |theta| the free response after the move reaches,
  ``sum_i |eta_i| A_i`` and ``sum_i |theta_i| A_i`` with ``A_i`` each mode's envelope at
  the end (:func:`msic.plant.model.merit.residual_envelopes`).  For undamped modes whose
  frequencies are not commensurate (the crane's) the modes' phases line up again and again,
  so this is the supremum of |eta| over the time after the move; with damping it bounds it.
  A finite record sees less: for the commands of ``msic compare`` on the default crane's
  nominal move the largest |eta| over one period of the swing after the move (what
  ``msic-hil stream`` measures) is 1-24 % below it, over 10 periods 0-12 % below: a
  record-based figure depends on the record's length (and rewards a command whose modes
  happen to be out of phase in that record).

Pure: the closed-form simulator (:func:`msic.plant.model.simulate.simulate`) at the ticks and
the modal state at the end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msic.core.modal import jump_state, residual_amplitude
from msic.core.profile import Profile
from msic.errors import check_positive
from msic.plant.model.simulate import simulate
from msic.plant.model.slosh_model import ModalModel
from msic.types import FloatArray

__all__ = ["WallFigures", "mode_residuals", "wall_figures", "wall_residual"]


@dataclass(frozen=True)
class WallFigures:
    """Wall elevation (m) and swing (rad) on every mode of a model for one played command."""

    wall_residual: float
    swing_residual: float
    wall_peak: float | None
    """At the ticks of the move; None when not asked for (``rate`` None)."""
    swing_peak: float | None
    n_modes: int
    """The modes the figures are on (all the model's)."""


def wall_residual(model: ModalModel, played: Profile) -> tuple[float, float]:
    """The largest |eta| (m) and |theta| (rad) the free response after ``played`` reaches.

    Parameters
    ----------
    model : ModalModel
        The crane model with all its modes.
    played : Profile
        The command (as the drive plays it).

    Returns
    -------
    (float, float)
        ``sum_i |eta_i| A_i`` and ``sum_i |theta_i| A_i`` (module docstring).
    """
    eta, theta = mode_residuals(model, played)
    return float(eta.sum()), float(theta.sum())


def mode_residuals(model: ModalModel, played: Profile) -> tuple[FloatArray, FloatArray]:
    """Each mode's share of :func:`wall_residual`: ``|eta_i| A_i`` (m) and ``|theta_i| A_i``
    (rad), one per mode of ``model``.

    Parameters
    ----------
    model : ModalModel
        The crane model with all its modes.
    played : Profile
        The command (as the drive plays it).

    Returns
    -------
    (ndarray, ndarray)
        Wall elevation and swing amplitude per mode after the move.
    """
    times, sizes = played.jumps()
    nz = sizes != 0.0         # a tick grid repeats values: skip the jumps that add nothing
    q, qd = jump_state(times[nz], sizes[nz], model.freqs, model.zetas, float(played.t[-1]))
    env = np.abs(model.p) * residual_amplitude(q, qd, model.freqs, model.zetas)
    return np.abs(model.eta_rel) * env, np.abs(model.theta) * env


def wall_figures(model: ModalModel, played: Profile, rate: float | None) -> WallFigures:
    """Peaks during the move at the ticks and the residual after it, every mode of ``model``.

    Parameters
    ----------
    model : ModalModel
        The crane model with all its modes.
    played : Profile
        The command as the drive plays it, from t = 0 (its end is the last move tick).
    rate : float or None
        Ticks per second (None: the residual only).

    Returns
    -------
    WallFigures

    Raises
    ------
    InputError
        ``rate`` not positive and finite.
    """
    wall, swing = wall_residual(model, played)
    peak_eta = peak_theta = None
    if rate is not None:
        rate = check_positive("rate", rate, "Hz")
        resp = simulate(model, played, np.arange(round(played.duration * rate) + 1) / rate)
        peak_eta = float(np.max(np.abs(resp.eta_rel)))
        peak_theta = float(np.max(np.abs(resp.theta)))
    return WallFigures(wall, swing, peak_eta, peak_theta, model.n_modes)
