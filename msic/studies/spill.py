"""The minimum move time against the bound on sloshing: the optimal-spill command's curve.

For every stage length ``n`` (ticks) the LP of :func:`msic.grid.optimal_spill_search.tightest`
gives the tightest bound on |eta| at every tick that any stage of ``n`` ticks meets
(with every designed mode at rest, ``|a| <= a_max``, the velocity within
``v_max``); the move of that stage (stage, whole ticks of cruise, the stage
negated: :func:`msic.grid.optimal.optimal_move`) takes ``T(n)``.  The points
``(bound(n), T(n))`` from the unbounded optimum's ``n`` up to the longest stage
looked at are the corners of the staircase T(bound): the fewest ticks for each
bound.  Beside it: TORB, MSIC-ZV and MSIC-ZVD, each at its own peak |eta| during
the move and its T, all played at the drive's rate through the same modes of the
crane model (:func:`msic.plant.model.simulate.simulate`).  Pure: no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from msic.core.profile import Profile
from msic.types import FloatArray

__all__ = ["SpillCurve", "move_peaks", "spill_curve"]


@dataclass(frozen=True)
class SpillCurve:
    """T against the bound on |eta| (m); the commands beside it as (name, peak, T)."""

    ticks: tuple[int, ...]
    """Stage lengths, ticks (the first: the unbounded optimum's)."""
    eta_bound: FloatArray
    """Tightest |eta| bound per stage length, m (the first: the unbounded optimum's peak)."""
    T: FloatArray
    """Move time per stage length, s."""
    others: tuple[tuple[str, float, float], ...]
    rate: float
    lp_solves: int
    seconds: float
    n_modes: int = 0
    """Modes the bound and the peaks are on (the wall: every plant mode)."""
    guard_modes: int = 0
    """Modes of the guard model the bound also holds on (0: none)."""


def move_peaks(model: object, profile: Profile, rate: float) -> tuple[float, float]:
    """Largest |eta| (m) and |theta| (rad) at the drive's ticks of a move.

    Parameters
    ----------
    model : ModalModel
        The crane model (its modes the command is checked on).
    profile : Profile
        The move as played.
    rate : float
        Tick rate, Hz.

    Returns
    -------
    (float, float)
    """
    from msic.plant.model.simulate import simulate

    r = simulate(model, profile, np.arange(round(profile.duration * rate) + 1) / rate)
    return float(np.max(np.abs(r.eta_rel))), float(np.max(np.abs(r.theta)))


def spill_curve(model: object, a_max: float, v_max: float, distance: float,
                rate: float = 1000.0, points: int = 10, time_limit: float = 120.0,
                plant: object = None, guard: object = None) -> SpillCurve:
    """The staircase T(bound on |eta|) of the stage variant, and TORB, MSIC-ZV, MSIC-ZVD.

    Parameters
    ----------
    model : ModalModel
        The crane model cut to the designed modes (``ModalModel.first(k)``).
    a_max, v_max, distance : float
        m/s^2, m/s, m.
    rate : float
        Tick rate, Hz.
    points : int
        Stage lengths from the unbounded optimum's to the longest one (``tick_factor``
        times it, or what the distance allows), spaced quadratically.
    time_limit : float
        Seconds for all the LPs together.
    plant : ModalModel or None
        The crane model with every mode (its lowest are ``model``'s): the bound and the
        peaks on all of them, the wall; None: on ``model``'s modes.
    guard : ModalModel or None
        With ``plant``: the crane with more sloshing modes, bounded too.

    Returns
    -------
    SpillCurve

    Raises
    ------
    MsicError
        A command cannot be designed for this move.
    """
    import time

    from msic.baselines.torb import torb
    from msic.core.move import plan_move
    from msic.grid.optimal import OptimalOptions, SpillBound, optimal_move
    from msic.grid.optimal_options import SPILL_TICK_FACTOR
    from msic.grid.optimal_search import TickSearch
    from msic.grid.optimal_spill import WallBound
    from msic.grid.optimal_spill_search import tightest
    from msic.grid.playback import sampled_profile

    t0 = time.perf_counter()
    judged = model if plant is None else plant
    w, z = np.asarray(model.freqs), np.asarray(model.zetas)           # type: ignore[attr-defined]
    free = optimal_move(w, a_max, v_max, distance, rate, z,
                        OptimalOptions(time_limit=time_limit))
    assert free.stage is not None
    eta0 = move_peaks(judged, free.profile, rate)[0]
    if guard is not None:
        eta0 = max(eta0, move_peaks(guard, free.profile, rate)[0])
    n0 = free.stage.n
    cap = min(int(np.ceil(SPILL_TICK_FACTOR * n0)), int(np.floor(distance / v_max * rate
                                                                  + 1e-9)))
    # denser near the unbounded optimum, where the bound falls fastest
    frac = np.linspace(0.0, 1.0, max(points, 2)) ** 2
    ns = np.unique(np.round(n0 + frac * (max(cap, n0) - n0)).astype(int))
    spill = (SpillBound.of(model, eta0, None) if plant is None else
             WallBound.of_model(plant, eta0, None, guard=guard))
    if plant is not None:       # the stage's bound then holds through any cruise
        spill = replace(spill, through_cruise=True)
    search = TickSearch(w, z, a_max, v_max, v_max, rate,
                        OptimalOptions(time_limit=time_limit, spill=spill))
    ts = 1.0 / rate
    bounds, Ts = [], []
    for n in ns:
        lam, _ = tightest(search, int(n))
        n_c = int(np.ceil((distance / v_max - n * ts) * rate - 1e-9))
        bounds.append(min(lam, 1.0) * eta0)
        Ts.append((2 * n + n_c) * ts)
    bounds[0] = eta0
    others = []
    for name, prof in (("TORB", torb(a_max, v_max, distance).profile),
                       ("MSIC-ZV", plan_move(w, a_max, v_max, distance, z).profile),
                       ("MSIC-ZVD", plan_move(w, a_max, v_max, distance, z,
                                              zvd_modes="all").profile)):
        played = sampled_profile(prof, rate)
        peak = move_peaks(judged, played, rate)[0]
        if guard is not None:
            peak = max(peak, move_peaks(guard, played, rate)[0])
        others.append((name, peak, float(prof.duration)))
    return SpillCurve(tuple(int(n) for n in ns), np.array(bounds), np.array(Ts),
                      tuple(others), float(rate),
                      free.lp_solves + search.solves, time.perf_counter() - t0,
                      int(judged.n_modes),                        # type: ignore[attr-defined]
                      0 if guard is None else int(guard.n_modes))  # type: ignore[attr-defined]
