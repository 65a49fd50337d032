"""The paper's figures of merit for a move on the plant.

- ``theta_rms``, ``eta_rms``: rms over the record, 801 samples at 0.01 s from
  the move's start (section 4.2.1), eta the free surface at the right wall
  relative to the container, eta(W/2, t);
- ``eta_peak``: the largest |eta| in the record (the transient, section 4.2.2);
- the residual after the move: the envelope of the free oscillation each mode
  is left with at T (Eq. 11's terms, damped form of :mod:`msic.core.modal`), summed
  with the output coefficients into a bound on |theta| and |eta| thereafter;
- ``vib_amp``: Eq. 14, ``theta_rms + eta_rms / h_a`` (h_a the actual depth).

:func:`sweep_vib_amp` evaluates one command on many plants (Figure 15).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike

from msic.core.modal import modal_state
from msic.core.profile import Profile
from msic.errors import DesignError
from msic.plant.model.crane import CraneParams
from msic.plant.model.simulate import RECORD_DT, RECORD_T_END, Response, record_times, simulate
from msic.plant.model.slosh_model import ModalModel, modal_model
from msic.types import FloatArray

__all__ = [
    "Merit", "SweepResult", "figures_of_merit", "merit_of", "residual_envelopes", "rms",
    "sweep_vib_amp", "vib_amp",
]


def rms(x: ArrayLike) -> float:
    """Root mean square of the samples ``x``.

    Parameters
    ----------
    x : array_like

    Returns
    -------
    float

    Raises
    ------
    DesignError
        ``x`` empty.
    """
    a = np.asarray(x, dtype=float)
    if a.size == 0:
        raise DesignError("record", "empty", "at least one sample")
    return float(np.sqrt(np.mean(a**2)))


def vib_amp(theta_rms: float, eta_rms: float, h: float) -> float:
    """Eq. 14: theta_rms (rad) + eta_rms / h_a.

    Parameters
    ----------
    theta_rms : float
        Swing angle rms, rad.
    eta_rms : float
        Wall elevation rms, m.
    h : float
        The liquid depth h_a that normalizes eta, m.

    Returns
    -------
    float
    """
    return float(theta_rms + eta_rms / h)


@dataclass(frozen=True)
class Merit:
    """Figures of merit of one move on one plant (SI units: rad, m, s)."""

    T: float
    theta_rms: float
    eta_rms: float
    eta_peak: float
    theta_peak: float
    residual_theta: float
    """Bound on |theta| after T: sum_i |coef_i| * envelope_i."""
    residual_eta: float
    residual_amp: float
    """Eq. 11: sum_i sqrt(q_i^2 + (q_i'/w_i)^2) at T (damped envelope), q_i as in Eq. 1."""
    vib_amp: float
    eta_abs_rms: float
    record_end: float
    n_samples: int

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def residual_envelopes(model: ModalModel, profile: Profile) -> FloatArray:
    """Each mode's free-oscillation envelope after the profile ends (m or rad per q_i).

    Parameters
    ----------
    model : ModalModel
    profile : Profile

    Returns
    -------
    ndarray
        One envelope per mode.
    """
    st = modal_state(profile, model.freqs, model.zetas)
    return np.abs(model.p) * st.amplitude


def merit_of(model: ModalModel, profile: Profile, response: Response) -> Merit:
    """The figures of merit of an already simulated ``response``.

    Parameters
    ----------
    model : ModalModel
    profile : Profile
        The command simulated.
    response : Response
        Its simulation on ``model`` (:func:`msic.plant.model.simulate.simulate`).

    Returns
    -------
    Merit
    """
    env = residual_envelopes(model, profile)
    th, eta = response.theta, response.eta_rel
    return Merit(
        T=profile.duration,
        theta_rms=rms(th),
        eta_rms=rms(eta),
        eta_peak=float(np.max(np.abs(eta))),
        theta_peak=float(np.max(np.abs(th))),
        residual_theta=float(np.abs(model.theta) @ env),
        residual_eta=float(np.abs(model.eta_rel) @ env),
        residual_amp=float(env.sum()),
        vib_amp=vib_amp(rms(th), rms(eta), model.params.h),
        eta_abs_rms=rms(response.eta_abs),
        record_end=float(response.t[-1]),
        n_samples=int(response.t.size),
    )


def figures_of_merit(model: ModalModel, profile: Profile, t_end: float = RECORD_T_END,
                     dt: float = RECORD_DT) -> Merit:
    """Simulate ``profile`` on ``model`` over the paper's record and measure it.

    Parameters
    ----------
    model : ModalModel
    profile : Profile
    t_end, dt : float
        Record length and sample interval, s.

    Returns
    -------
    Merit

    Raises
    ------
    InputError
        A record that cannot be sampled (:func:`msic.plant.model.simulate.record_times`).
    """
    return merit_of(model, profile, simulate(model, profile, record_times(t_end, dt)))


@dataclass(frozen=True)
class SweepResult:
    """Eq. 14 (and its parts) of one command across plants."""

    params: tuple[CraneParams, ...]
    vib_amp: FloatArray
    theta_rms: FloatArray
    eta_rms: FloatArray
    residual_eta: FloatArray


def sweep_vib_amp(profile: Profile, plants: Iterable[CraneParams], n_slosh: int = 6,
                  zetas: ArrayLike | None = None, t_end: float = RECORD_T_END,
                  dt: float = RECORD_DT,
                  progress: Callable[[int], None] | None = None) -> SweepResult:
    """One command, many plants: the study of the paper's Figure 15.

    ``progress(1)`` is called after each plant (e.g. a click progress bar's update).

    Parameters
    ----------
    profile : Profile
        The command, designed once.
    plants : iterable of CraneParams
        The plants it runs on.
    n_slosh : int
        Sloshing modes per plant model.
    zetas : array_like, optional
        Modal damping [0].
    t_end, dt : float
        Record length and sample interval, s.
    progress : callable, optional

    Returns
    -------
    SweepResult
        Eq. 14 and the rms values per plant.

    Raises
    ------
    MsicError
        A plant or record out of range.
    """
    times = record_times(t_end, dt)
    rows = []
    plist = tuple(plants)
    for prm in plist:
        mdl = modal_model(prm, n_slosh, zetas)
        m = merit_of(mdl, profile, simulate(mdl, profile, times))
        rows.append((m.vib_amp, m.theta_rms, m.eta_rms, m.residual_eta))
        if progress is not None:
            progress(1)
    arr = np.array(rows, dtype=float).reshape(-1, 4)
    return SweepResult(plist, arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3])
