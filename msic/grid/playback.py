"""Playback at a drive's rate: the per-tick piecewise-constant acceleration a drive holds.

Vocabulary: a drive runs on a *tick grid* ``t_k = t_0 + k / rate``; in each
tick it holds one acceleration.  The command it is given is any
:class:`~msic.core.profile.Profile`; what it plays is :func:`sampled_profile`.

The acceleration held in tick k is the one that carries the commanded motion
from tick edge to tick edge::

    a_k = (v(t_{k+1}) - v(t_k)) / T_s

(the mean of the commanded acceleration over the tick; ``v`` the command's
exact velocity, constant after the command ends).  For a command whose
switches all lie on the grid this *is* the command, exactly, so playing back
the optimal digital command (:mod:`msic.grid.optimal`) changes nothing; for any
other it is a box-filtered copy whose velocity agrees at every tick edge.

Why not the second difference of the sampled positions,
``(x_{k+1} - 2 x_k + x_{k-1}) / T_s^2``?  For a command on the grid that
gives ``(a_{k-1} + a_k) / 2``, the neighbouring ticks averaged (not exact);
and reproducing the sampled positions tick by tick instead
(``a_k = 2 (x_{k+1} - x_k - v_k T_s) / T_s^2``) is exact on the grid but,
for a switch inside a tick, rings at the Nyquist frequency for ever
(+-50 % of the step, never decaying).  The mean acceleration is exact where
the second-difference drive would be, and is what a drive following sampled
position *and* velocity setpoints (cyclic synchronous position with velocity
feed-forward) holds.  Positions at the tick edges then differ from the
command's by at most ``|jump| T_s^2 / 8`` per off-grid switch.
"""

from __future__ import annotations

import numpy as np

from msic.core.profile import Profile
from msic.errors import check_positive

__all__ = ["GRID_TOL", "sampled_profile", "tick_count"]

GRID_TOL = 1e-9
"""A command end within this many ticks of a tick edge ends on that edge."""


def tick_count(profile: Profile, rate: float) -> int:
    """Ticks needed to play ``profile`` back: ceil(duration * rate), grid-tolerant.

    Parameters
    ----------
    profile : Profile
        The command.
    rate : float
        Hz.

    Returns
    -------
    int
        At least 1.

    Raises
    ------
    InputError
        ``rate`` not a positive number.
    """
    rate = check_positive("rate", rate, "Hz")
    return max(int(np.ceil(profile.duration * rate - GRID_TOL)), 1)


def sampled_profile(profile: Profile, rate: float) -> Profile:
    """What a drive at ``rate`` Hz plays for ``profile``: one mean acceleration per tick.

    The grid starts at ``profile.t[0]`` and covers the command (its last tick
    may run past the end, where the command's acceleration is zero).

    Parameters
    ----------
    profile : Profile
        The command.
    rate : float
        Hz.

    Returns
    -------
    Profile
        One held acceleration per tick, same initial velocity and position.

    Raises
    ------
    InputError
        ``rate`` not a positive number.
    """
    rate = check_positive("rate", rate, "Hz")
    n = tick_count(profile, rate)
    ts = 1.0 / rate
    edges = profile.t[0] + ts * np.arange(n + 1)
    v = profile.velocity(edges)
    v[-1] = profile.velocity(np.array([max(edges[-1], profile.t[-1])]))[0]
    # differences of the exact velocity at the edges; the velocity accumulates from v0 again
    a = np.diff(v) * rate
    return Profile(edges, a, profile.v0, profile.x0, h=np.full(n, ts))
