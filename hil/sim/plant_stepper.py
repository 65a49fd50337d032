"""The crane, advanced one drive period at a time: exact zero-order-hold modal stepping.

Each mode obeys ``q'' + 2 zeta w q' + w^2 q = p a`` with the jib acceleration
``a`` constant over the tick, so one period is exactly ``x+ = Phi x + Gamma a``
with ``[Phi Gamma] = expm([[A, B], [0, 0]] T)`` (computed once).  Stepping
with the acceleration the axis really had reproduces the closed form of
``msic.core.modal`` to rounding, whatever the host's timing: time here is virtual.

Swing angle theta and wall elevation eta are linear in the modal coordinates:
``y = c . q + d . q'``.  Names as in the paper: w the modal frequency (rad/s),
zeta its damping ratio, p its participation factor, a the jib acceleration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from msic.core.modal import check_modes
from msic.errors import check_positive
from msic.types import FloatArray

__all__ = ["ModalPlant", "PlantStepper", "zoh_matrices"]


@dataclass(frozen=True)
class ModalPlant:
    """Modes (rad/s, damping, participation p) and the two outputs' coefficients."""

    freqs: FloatArray
    zetas: FloatArray
    p: FloatArray
    c_theta: FloatArray
    c_eta: FloatArray
    d_theta: FloatArray
    d_eta: FloatArray
    source: str = "freqs"

    @staticmethod
    def from_freqs(freqs: ArrayLike, zetas: ArrayLike | None = None) -> ModalPlant:
        """Stand-in crane from bare modes: p = 1, swing = mode 1, elevation = the others.

        Used until (or unless) the crane simulator provides participation factors.

        Parameters
        ----------
        freqs : array_like
            Modes, rad/s.
        zetas : array_like, optional
            Damping ratios, one or one per mode [0].

        Returns
        -------
        ModalPlant
            The stand-in plant.

        Raises
        ------
        MsicError
            Modes or damping that ``msic.core.modal.check_modes`` refuses.
        """
        w, z = check_modes(freqs, zetas)
        ones = np.ones_like(w)
        first = np.zeros_like(w)
        first[0] = 1.0
        rest = ones - first if w.size > 1 else first.copy()
        zero = np.zeros_like(w)
        return ModalPlant(w, z, ones, first, rest, zero, zero.copy(), "freqs")

    def outputs(self, q: FloatArray, qd: FloatArray) -> tuple[float, float]:
        """Swing angle theta (rad) and wall elevation eta (m) of the modal state."""
        theta = float(self.c_theta @ q + self.d_theta @ qd)
        eta = float(self.c_eta @ q + self.d_eta @ qd)
        return theta, eta


def zoh_matrices(plant: ModalPlant, period: float) -> tuple[FloatArray, FloatArray]:
    """Phi (m, 2, 2) and Gamma (m, 2) of every mode over one period.

    Parameters
    ----------
    plant : ModalPlant
        The modes.
    period : float
        The drive period T, s.

    Returns
    -------
    tuple of FloatArray
        Phi and Gamma of ``x+ = Phi x + Gamma a`` per mode.

    Raises
    ------
    InputError
        A period that is not positive and finite.
    """
    from scipy.linalg import expm  # here, not at import: no command's --help pulls scipy

    T = check_positive("period", period, "s")
    m = plant.freqs.size
    phi = np.empty((m, 2, 2))
    gam = np.empty((m, 2))
    for i, (w, z, p) in enumerate(zip(plant.freqs, plant.zetas, plant.p, strict=True)):
        aug = np.array([[0.0, 1.0, 0.0], [-w * w, -2 * z * w, p], [0.0, 0.0, 0.0]])
        e = expm(aug * T)
        phi[i] = e[:2, :2]
        gam[i] = e[:2, 2]
    return phi, gam


class PlantStepper:
    """The modal state, stepped one period per call with that period's acceleration."""

    def __init__(self, plant: ModalPlant, period: float) -> None:
        self.plant = plant
        self.period = period
        phi, gam = zoh_matrices(plant, period)
        # per mode (f00, f01, f10, f11, g0, g1) as Python floats: for a handful of modes a
        # plain loop is several times cheaper than numpy's per-call overhead, and does the same
        # multiply-adds in the same order as the vector form (bitwise the same state)
        self._rows = [tuple(float(v) for v in r) for r in zip(
            phi[:, 0, 0], phi[:, 0, 1], phi[:, 1, 0], phi[:, 1, 1], gam[:, 0], gam[:, 1],
            strict=True)]
        self._q = [0.0] * plant.freqs.size
        self._qd = [0.0] * plant.freqs.size
        self._arrays: tuple[FloatArray, FloatArray] | None = None
        self.steps = 0

    @property
    def q(self) -> FloatArray:
        """Modal coordinates (a new array after each step, as before)."""
        return self._state()[0]

    @q.setter
    def q(self, value: ArrayLike) -> None:
        self._q = [float(v) for v in np.asarray(value, dtype=float)]
        self._arrays = None

    @property
    def qd(self) -> FloatArray:
        """Modal velocities."""
        return self._state()[1]

    @qd.setter
    def qd(self, value: ArrayLike) -> None:
        self._qd = [float(v) for v in np.asarray(value, dtype=float)]
        self._arrays = None

    def _state(self) -> tuple[FloatArray, FloatArray]:
        if self._arrays is None:
            self._arrays = (np.array(self._q), np.array(self._qd))
        return self._arrays

    def step(self, accel: float) -> None:
        """One period with jib acceleration ``accel`` (m/s^2) held over it."""
        accel = float(accel)
        q: list[float] = []
        qd: list[float] = []
        for (f00, f01, f10, f11, g0, g1), x, v in zip(self._rows, self._q, self._qd,
                                                      strict=True):
            q.append(f00 * x + f01 * v + g0 * accel)
            qd.append(f10 * x + f11 * v + g1 * accel)
        self._q, self._qd, self._arrays = q, qd, None
        self.steps += 1

    def outputs(self) -> tuple[float, float]:
        """Swing angle theta (rad) and wall elevation eta (m) now."""
        q, qd = self._state()
        pl = self.plant
        return (float(pl.c_theta @ q + pl.d_theta @ qd), float(pl.c_eta @ q + pl.d_eta @ qd))
