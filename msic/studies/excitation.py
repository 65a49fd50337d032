"""Excitation moves for calibration: what the drive plays so the load shows its modes.

One registry, :data:`EXCITATIONS`, read by ``msic-hil calibrate --excitation``:

- ``trapezoid``: the rigid-body time-optimal move over ``distance`` (TORB, the
  paper's section 4.1 reference: a_max, cruise at v_max, -a_max), the move whose
  residual the shaped command is compared with;
- ``chirp``: a swept sine of acceleration from ``w_lo`` to ``w_hi`` rad/s (linear in
  frequency, ``duration`` s), its mean taken out so it ends at rest, scaled to
  the largest amplitude within a_max and v_max: every mode in the sweep is
  driven near resonance, whatever its frequency.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from msic.baselines.torb import torb
from msic.core.profile import Profile
from msic.errors import check_choice, check_positive

__all__ = ["EXCITATIONS", "Excitation", "chirp", "excitation"]


@dataclass(frozen=True)
class Excitation:
    """One entry of the registry: its description and builder."""

    description: str
    build: Callable[[float, float, float, float], Profile]
    """(a_max, v_max, distance, rate) -> the move's acceleration profile."""


def chirp(a_max: float, v_max: float, rate: float, w_lo: float = 2.0, w_hi: float = 30.0,
          duration: float = 10.0) -> Profile:
    """A swept-sine acceleration held per drive tick, at rest at both ends.

    Parameters
    ----------
    a_max, v_max : float
        Limits, m/s^2 and m/s: the sweep is scaled to the largest within both.
    rate : float
        Drive ticks per second.
    w_lo, w_hi : float
        Sweep from, to, rad/s.
    duration : float
        Sweep length, s.

    Returns
    -------
    Profile
        One constant acceleration per tick.
    """
    for name, value, unit in (("a_max", a_max, "m/s^2"), ("v_max", v_max, "m/s"),
                              ("rate", rate, "Hz"), ("w_lo", w_lo, "rad/s"),
                              ("w_hi", w_hi, "rad/s"), ("duration", duration, "s")):
        check_positive(name, value, unit)
    n = max(int(round(duration * rate)), 2)
    t = (np.arange(n) + 0.5) / rate
    phase = w_lo * t + (w_hi - w_lo) * t**2 / (2 * duration)
    a = np.sin(phase) * np.sin(np.pi * t / duration) ** 2     # tapered: no jerk at the ends
    a -= a.mean()                                              # ends at rest
    v = np.cumsum(a) / rate
    scale = min(a_max / np.max(np.abs(a)), v_max / np.max(np.abs(v)))
    return Profile(np.arange(n + 1) / rate, a * scale)


def _trapezoid(a_max: float, v_max: float, distance: float, rate: float) -> Profile:
    return torb(a_max, v_max, distance).profile


def _chirp(a_max: float, v_max: float, distance: float, rate: float) -> Profile:
    return chirp(a_max, v_max, rate)


EXCITATIONS: dict[str, Excitation] = {
    "trapezoid": Excitation("the rigid-body time-optimal move over the distance (TORB)",
                            _trapezoid),
    "chirp": Excitation("a swept sine of acceleration, 2-30 rad/s in 10 s, within a_max and "
                        "v_max, ending at rest", _chirp),
}
"""The excitations ``--excitation`` offers."""


def excitation(name: str, a_max: float, v_max: float, distance: float, rate: float) -> Profile:
    """The profile of excitation ``name``.

    Parameters
    ----------
    name : str
        A key of :data:`EXCITATIONS`.
    a_max, v_max, distance, rate : float
        Limits (m/s^2, m/s), travel (m), drive rate (Hz).

    Returns
    -------
    Profile

    Raises
    ------
    InputError
        An unknown name.
    """
    check_choice("excitation", name, EXCITATIONS)
    return EXCITATIONS[name].build(a_max, v_max, distance, rate)
