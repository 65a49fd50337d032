"""TORB: the time-optimal rigid-body bang-coast-bang command (section 4.1).

Full acceleration ``a_max`` until ``v_max``, cruise, full deceleration; the
unshaped baseline every shaped command is measured against.  A distance too
short to reach ``v_max`` gives the bang-bang triangle with peak velocity
``sqrt(d a_max)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from msic.core.move import RestToRestTiming, rest_to_rest
from msic.core.profile import Profile
from msic.errors import check_positive

__all__ = ["Torb", "torb"]


@dataclass(frozen=True)
class Torb(RestToRestTiming):
    a_max: float
    v_max: float
    distance: float

    @property
    def v_cruise(self) -> float:
        return min(self.v_max, float(np.sqrt(self.distance * self.a_max)))

    @property
    def tau_a(self) -> float:
        return self.v_cruise / self.a_max

    @cached_property
    def profile(self) -> Profile:
        return rest_to_rest(Profile(np.array([0.0, self.tau_a]), np.array([self.a_max])),
                            self.distance)


def torb(a_max: float = 1.0, v_max: float = 0.4, distance: float = 1.5) -> Torb:
    """The bang-coast-bang move; T = v_max/a_max + d/v_max when v_max is reached.

    Parameters
    ----------
    a_max : float
        Acceleration limit, m/s^2.
    v_max : float
        Velocity limit, m/s.
    distance : float
        Move distance, m.

    Returns
    -------
    Torb
        The move's timing and acceleration profile.
    """
    return Torb(check_positive("a_max", a_max, "m/s^2"), check_positive("v_max", v_max, "m/s"),
                check_positive("distance", distance, "m"))
