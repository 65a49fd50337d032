"""The full rest-to-rest move of section 2.2: accelerate, cruise, decelerate.

The deceleration stage is the acceleration stage negated (u''_d = -u''_a),
so it leaves every designed mode at rest on its own, damped or not; then
``s_d = v tau_a - s_a`` (``= s_a`` when the steps are symmetric, as they are
for zeta = 0), the cruise covers ``s_c = d - s_a - s_d = d - v tau_a`` in
``tau_c = s_c / v`` and ``T = 2 tau_a + tau_c = tau_a + d / v``.

The velocity during the stage may overshoot its end value (ZVD commands do,
by a few per cent): the whole move keeps |u'| <= v_max, so the cruise is then
lower than ``v_max``.  A distance too short to cruise at ``v_max`` (``d < v_max
tau_a``) is moved at a lower cruise velocity too.  In both cases the planner
takes the stage length that minimizes T with ``tau_c >= 0``, |A_k| <= a_max and
|u'| <= v_max, and the move reports which limit set the cruise velocity.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from msic.core.design import DesignModes, StepCommand, amplitudes_batch, design_modes, design_steps
from msic.core.fastest import check_magnitude, fastest_tau_a
from msic.core.modal import ModalState, modal_state
from msic.core.profile import Profile, cruise_profile
from msic.errors import DesignError, InfeasibleError, check_positive

__all__ = [
    "CRUISE_SNAP", "Move", "RestToRestTiming", "Stage", "StageMove", "move_from_stage",
    "plan_move", "rest_to_rest",
]


class RestToRestTiming:
    """Cruise time and move time of a stage-cruise-negated-stage move (section 2.2):
    ``tau_c = (d - v tau_a) / v`` (never negative) and ``T = 2 tau_a + tau_c``, from
    ``distance``, ``v_cruise`` and ``tau_a``."""

    distance: float
    v_cruise: float
    tau_a: float

    @property
    def tau_c(self) -> float:
        return max(self.distance - self.v_cruise * self.tau_a, 0.0) / self.v_cruise

    @property
    def T(self) -> float:
        return 2 * self.tau_a + self.tau_c


class Stage(Protocol):
    """An acceleration stage: its end velocity, length and acceleration profile."""

    @property
    def v_f(self) -> float: ...
    @property
    def tau_a(self) -> float: ...
    @property
    def profile(self) -> Profile: ...


class StageMove(RestToRestTiming):
    """Stage, cruise at its end velocity, stage negated (:func:`rest_to_rest`), from
    ``stage`` and ``distance``."""

    stage: Stage
    distance: float

    @property
    def v_cruise(self) -> float:
        return self.stage.v_f

    @property
    def tau_a(self) -> float:
        return self.stage.tau_a

    @cached_property
    def profile(self) -> Profile:
        return rest_to_rest(self.stage.profile, self.distance)


@dataclass(frozen=True)
class Move(StageMove):
    """A rest-to-rest move built from one MSIC acceleration stage."""

    stage: StepCommand
    distance: float
    v_max: float
    limited_by: str
    """What set the cruise velocity: 'v_max'; 'distance' (too short to reach v_max); or
    'v_peak' (the stage's velocity overshoots its end value, so the cruise is lowered until
    that peak is v_max)."""

    @property
    def s_a(self) -> float:
        return self.stage.s_a

    @property
    def s_d(self) -> float:
        return self.v_cruise * self.tau_a - self.s_a

    def state_after(self, freqs: ArrayLike, zetas: ArrayLike | None = None,
                    stage: str = "move") -> ModalState:
        """Modal state (p = 1) at the end of the 'accel' stage or of the whole 'move'."""
        prof = self.stage.profile if stage == "accel" else self.profile
        return modal_state(prof, freqs, zetas)


def rest_to_rest(stage: Profile, distance: float) -> Profile:
    """The stage, a cruise at its end velocity, the stage negated: covers ``distance``.

    Shared by every command built from one acceleration stage (MSIC, TOZV, TORB).

    Parameters
    ----------
    stage : Profile
        Acceleration stage from rest to its end velocity.
    distance : float
        Travel d, m (at least twice the stage's own distance).

    Returns
    -------
    Profile
        The whole move.
    """
    v = stage.v_end
    tau_c = max(distance - v * stage.duration, 0.0) / v
    down = Profile(stage.t, -stage.a, h=stage.h)
    return stage.then(cruise_profile(tau_c)).then(down)


def move_from_stage(stage: StepCommand, distance: float, v_max: float | None = None,
                    limited_by: str = "v_max") -> Move:
    """The move over ``distance`` with this acceleration stage (no search).

    Parameters
    ----------
    stage : StepCommand
    distance : float
        Travel d, m.
    v_max : float, optional
        The velocity limit asked for, m/s [the stage's v_f].
    limited_by : str
        What set the cruise velocity, for the report.

    Returns
    -------
    Move

    Raises
    ------
    InputError
        ``distance`` not positive.
    DesignError
        ``distance`` too short for the stage and its mirror.
    """
    d = check_magnitude("distance", distance, "m")
    if d < stage.v_f * stage.tau_a * (1 - 1e-12):
        raise DesignError("distance", d, f"at least v_cruise*tau_a = "
                          f"{stage.v_f * stage.tau_a:.6g} m for this stage")
    return Move(stage, d, stage.v_f if v_max is None else v_max, limited_by)


def plan_move(freqs: ArrayLike | DesignModes, a_max: float = 1.0, v_max: float = 0.4,
              distance: float = 1.5, zetas: ArrayLike | None = None,
              tau_a: float | None = None, zvd_modes: ArrayLike | str | None = None,
              virtual: ArrayLike | None = None) -> Move:
    """The MSIC move: the fastest stage at ``v_max`` (or the given ``tau_a``), then cruise.

    A given ``tau_a`` that breaks ``a_max`` raises :class:`InfeasibleError`
    naming the smallest feasible length.

    Parameters
    ----------
    freqs : array_like or DesignModes
        Natural frequencies w_i (rad/s), or modes already assembled.
    a_max : float
        Acceleration limit, m/s^2.
    v_max : float
        Cruise velocity v_f (the velocity limit), m/s.
    distance : float
        Travel d, m.
    zetas, zvd_modes, virtual
        As for :func:`msic.core.design.design_modes`.
    tau_a : float, optional
        Stage length, s [the fastest].

    Returns
    -------
    Move

    Raises
    ------
    InputError
        A limit not positive.
    InfeasibleError
        ``tau_a`` breaks ``a_max``, or no cruise fits the distance.
    """
    dm = freqs if isinstance(freqs, DesignModes) else design_modes(freqs, zetas, zvd_modes,
                                                                      virtual)
    a_max = check_positive("a_max", a_max, "m/s^2")
    v_max = check_positive("v_max", v_max, "m/s")
    d = check_magnitude("distance", distance, "m")
    if tau_a is not None:
        tau_a = check_positive("tau_a", tau_a, "s")
        unit = design_steps(dm, tau_a, 1.0)
        v, limited_by = _cruise_velocity(v_max, d / tau_a, _v_peak(unit))
        stage = unit.scaled(v)
        if stage.a_peak > a_max * (1 + 1e-12):
            fast = fastest_tau_a(dm, a_max, v_max)
            raise InfeasibleError(
                "tau_a", tau_a, f"a length whose steps stay within a_max={a_max:g} m/s^2",
                f"step {stage.binding_step} needs {stage.a_peak:.4g} m/s^2 at "
                f"{v:.4g} m/s; the smallest feasible tau_a reaching v_max={v_max:g} m/s "
                f"is {fast.tau_a:.6f} s")
        return Move(stage, d, v_max, limited_by)
    fast = fastest_tau_a(dm, a_max, v_max)
    r = _v_peak(fast.command) / v_max
    if d >= v_max * fast.tau_a and r <= 1 + 1e-12:
        return Move(fast.command, d, v_max, "v_max")
    # a feasible move: the fastest stage slowed to keep its peak and the distance
    v0 = min(v_max / max(r, 1.0), d / fast.tau_a)
    return _best_move(dm, a_max, v_max, d, fast.tau_a + d / v0 - d / v_max)


def _v_peak(stage: StepCommand) -> float:
    """max |u'(t)| over the stage (at step edges: the velocity is piecewise linear)."""
    return float(np.max(np.abs(stage.profile.v_edges)))


def _cruise_velocity(v_max: float, v_dist: float, peak_ratio: float) -> tuple[float, str]:
    """The largest cruise velocity a stage may reach, and which limit sets it."""
    v_peak_lim = v_max / max(peak_ratio, 1.0)
    v = min(v_max, v_dist, v_peak_lim)
    if v >= v_max:
        return v_max, "v_max"
    return v, ("distance" if v_dist <= v_peak_lim else "v_peak")


CRUISE_SNAP = 1e-6
"""A cruise shorter than this (s) left by the T minimization is the corner tau_c = 0 missed."""


def _stage_at(dm: DesignModes, tau: float, a_max: float, v_max: float,
              d: float) -> tuple[StepCommand, float, str]:
    """The unit-velocity stage of length tau, the largest cruise velocity it allows, the limit."""
    unit = design_steps(dm, tau, 1.0)
    v, limited_by = _cruise_velocity(v_max, d / tau, _v_peak(unit))
    if a_max / unit.a_peak < v:
        v, limited_by = a_max / unit.a_peak, "distance" if limited_by == "v_max" else limited_by
    return unit, v, limited_by


def _best_move(dm: DesignModes, a_max: float, v_max: float, d: float, tau_hi: float) -> Move:
    """Minimize T = tau + d / v(tau) over tau <= tau_hi, with the largest v a stage allows:

    v(tau) = min(v_max, a_max / g(tau), d / tau, v_max / r(tau)), where g is the
    peak |A_k| and r the peak |velocity| of the unit-velocity stage (Eq. 6 is linear
    in v_f); every term keeps the move within the limits and tau_c >= 0.
    """
    from scipy.optimize import minimize_scalar

    def v_of(taus: np.ndarray) -> np.ndarray:
        amps = amplitudes_batch(dm, taus, 1.0)
        g = np.max(np.abs(amps), axis=-1)
        r = np.max(np.abs(np.cumsum(amps, axis=-1)), axis=-1) * taus / dm.m
        ok = np.isfinite(g) & (g > 0)
        g, r = np.where(ok, g, np.inf), np.where(ok, np.maximum(r, 1.0), np.inf)
        v = np.minimum(np.minimum(v_max, a_max / g), np.minimum(d / taus, v_max / r))
        return np.maximum(v, 1e-300)            # v > 0, so T below stays finite

    # T >= tau + d / v_max, and a feasible move takes tau_hi + d / v_max: the optimum lies
    # below tau_hi.  g and r vary on the scale of the shortest period: the grid is that fine
    # (capped; beyond the cap a coarser grid can miss the best tau)
    period_min = 2 * np.pi / float(dm.freqs.max())
    n = int(min(max(2048, 16 * tau_hi / period_min), 65536))
    taus = np.linspace(tau_hi * 1e-3, tau_hi, n)
    T = taus + d / v_of(taus)
    i = int(np.argmin(T))
    lo, hi = taus[max(i - 1, 0)], taus[min(i + 1, taus.size - 1)]
    res = minimize_scalar(lambda x: x + d / v_of(np.array([x]))[0], bounds=(lo, hi),
                          method="bounded", options={"xatol": 1e-10})
    tau = float(res.x) if res.fun <= T[i] else float(taus[i])
    unit, v, limited_by = _stage_at(dm, tau, a_max, v_max, d)
    if 0 < d / v - tau < CRUISE_SNAP:
        # the optimum is the corner where the stage alone covers d; the minimizer stops a
        # hair short of it (a cruise of nanoseconds): end the stage on the corner instead
        x = d / v
        unit_x, v_x, limited_x = _stage_at(dm, x, a_max, v_max, d)
        if v_x >= d / x * (1 - 1e-12):
            tau, unit, v, limited_by = x, unit_x, v_x, limited_x
    if v < v_max:
        v *= 1 - 1e-12        # keep a_max, tau_c >= 0 and the peak on the safe side of rounding
    stage = unit.scaled(v)
    if stage.a_peak > a_max * (1 + 1e-9):
        raise InfeasibleError("distance", d, "a distance an MSIC can cover within a_max")
    return Move(stage, d, v_max, limited_by)
