"""From identified modes to a design: which modes, and which robust variant for their error.

Input shaping's rule of thumb (Singhose; the paper's section 4.4): a shaper is as
good as the frequencies it is designed for, so the variant must be robust over
the frequencies' uncertainty.  Here that is decided by the paper's own measure,
the insensitive range at a residual tolerance (5 %: the sensitivity curve of
section 4.4 / Figure 13, :func:`msic.core.robust.insensitive_range`), computed
for each candidate's fastest move:

1. the modes designed for: those carrying at least ``min_share`` of the
   strongest mode's amplitude in some signal (the paper designs for the swing and
   the first sloshing modes), the strongest kept; then the rule of
   :mod:`msic.studies.still` on what the sensors see: every mode left out is checked
   against the move designed without it, its residual after that move predicted from
   what the excitation left of it (Eq. 4-5, p = 1 both: the ratio needs no gain), and
   while some signal's predicted residual (``sum_i |a_i|``, the supremum of the free
   response) is over :data:`~msic.studies.still.STILL_FRACTION` of what the rigid-body
   time-optimal move (TORB) would leave there, or over the record's noise where that is
   larger (below it no record can show the difference), the mode contributing most (of
   those known to :data:`ADD_MAX_U`) is added (a weak mode after the excitation can be a
   strong one after a move whose steps happen to excite it: seen, 6.9x, in a crane's
   third mode); ``max_modes``, if given, caps the count;
2. the variant: the first of ZV (Eq. 6-7), ZVD (Eq. 12-13) and EI (section
   4.4.2, its band the uncertainty itself) whose insensitive range covers
   every designed mode's interval ``w (1 +- u)``; ZV is the fastest, so it is
   chosen whenever the modes are known well enough for it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike

from msic.baselines.torb import torb
from msic.core.modal import modal_state
from msic.core.move import Move, plan_move
from msic.core.profile import Profile
from msic.core.robust import ROBUST_VARIANTS, insensitive_range
from msic.errors import DesignError, check_choice
from msic.io.spec import DesignSpec
from msic.studies.still import STILL_FRACTION
from msic.types import FloatArray

__all__ = ["ADD_MAX_U", "CALIBRATE_RULE", "CREDIBLE_U", "CREDIBLE_ZETA", "EI_MIN_BAND",
           "DesignChoice", "Prediction", "choose_design", "credible_modes", "design_for_modes",
           "left_ratio", "select_modes"]

CREDIBLE_U, CREDIBLE_ZETA = 0.3, 0.5
"""A mode known to worse than +-30 % (90 %), or damped beyond zeta 0.5, is not one to design
for or to cancel: a noise realization's artefact (seen: 3.96 rad/s, zeta 0.99, +-256 %, beside a
3.33 rad/s swing; cancelling it left the load swinging)."""
ADD_MAX_U = 0.05
"""A left-out mode is added only when its relative 90 % half-width is at most this."""
CALIBRATE_RULE = ("every credible mode until each signal's predicted residual is at most "
                  "{pct:g} % of the rigid-body time-optimal move's there (or the record's "
                  "noise, if larger)")
"""The rule in words (the help formats it with ``pct``, :data:`~msic.studies.still.STILL_FRACTION`
in %)."""

EI_MIN_BAND = 0.05
"""EI's band is never narrower than +-5 %: closer virtual frequencies make a near-singular
solve (Eq. 7) and a slow move for no robustness gained over ZVD."""


@dataclass(frozen=True)
class DesignChoice:
    """The chosen variant, its move, and every candidate's insensitive ranges."""

    robust: str
    band: tuple[float, float]
    move: Move
    freqs: FloatArray
    zetas: FloatArray
    uncertainty: FloatArray
    """Relative half-width ``u`` of each mode's interval, as given."""
    ranges: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    """Per candidate tried: (lo, hi) insensitive range of each mode."""
    times: dict[str, float] = field(default_factory=dict)
    """Per candidate tried: its move time T, s."""
    reason: str = ""


@dataclass(frozen=True)
class Prediction:
    """What the chosen design is predicted to leave, per signal, and why it stopped adding."""

    reduction: FloatArray
    """Per signal: 1 - after / after the excitation, in rms over the modes."""
    residual: FloatArray
    """Per signal: ``sum_i |a_i|`` after the designed move (the free response's supremum)."""
    reference: FloatArray
    """Per signal: the same after the rigid-body time-optimal move (TORB)."""
    allowed: FloatArray
    """Per signal: the most the rule allows (``STILL_FRACTION`` x reference, or the noise)."""
    per_mode: FloatArray
    """(signals, modes): each of ``modes``' predicted amplitude after the designed move."""
    met: bool
    """Every signal within ``allowed``; False when the cap or the modes' uncertainty stopped
    the additions first."""
    modes: np.ndarray | None = None
    """The modes ``per_mode`` covers (the credible ones: indices of the identified)."""

    def left_out(self, designed: ArrayLike) -> list[int]:
        """The credible modes not in ``designed``, by their index."""
        return [int(i) for i in np.setdiff1d(np.asarray(self.modes), designed)]


def select_modes(amplitudes: ArrayLike, min_share: float = 0.02,
                 max_modes: int | None = None) -> np.ndarray:
    """Indices (ascending) of the modes worth designing for.

    Parameters
    ----------
    amplitudes : array_like
        (signals, modes) amplitudes as identified.
    min_share : float
        Least share of the strongest mode's amplitude in some signal.
    max_modes : int, optional
        Most modes kept (the strongest) [no cap].

    Returns
    -------
    ndarray
        Mode indices.

    Raises
    ------
    DesignError
        No mode, or a share or count out of range.
    """
    amp = np.atleast_2d(np.asarray(amplitudes, dtype=float))
    if not 0 <= min_share < 1:
        raise DesignError("min_share", min_share, "a fraction in [0, 1)")
    if max_modes is not None and (isinstance(max_modes, bool) or not isinstance(max_modes, int)
                                  or max_modes < 1):
        raise DesignError("max_modes", max_modes, "a positive integer, or None for no cap")
    if amp.size == 0:
        raise DesignError("modes", "none identified", "at least one mode to design for")
    peak = np.max(amp, axis=1, keepdims=True)
    share = np.max(amp / np.where(peak > 0, peak, 1.0), axis=0)
    keep = np.flatnonzero(share >= min_share)
    keep = keep[np.argsort(-share[keep])[:max_modes]]
    return np.sort(keep)


def choose_design(freqs: ArrayLike, zetas: ArrayLike, uncertainty: ArrayLike, a_max: float,
                  v_max: float, distance: float, tol: float = 0.05,
                  robust: str | None = None) -> DesignChoice:
    """The fastest of ZV, ZVD, EI whose insensitive range covers ``w (1 +- u)`` of every mode.

    Parameters
    ----------
    freqs, zetas : array_like
        The modes designed for (rad/s) and their damping ratios.
    uncertainty : array_like
        Relative half-width of each frequency's interval (e.g. its 90 % bound / w).
    a_max, v_max, distance : float
        The move: limits (m/s^2, m/s) and travel (m).
    tol : float
        Residual tolerance of the insensitive range (0.05: 5 %).
    robust : str, optional
        Force this variant (the ranges are still reported).

    Returns
    -------
    DesignChoice

    Raises
    ------
    DesignError
        Bad modes or limits; or no variant covering the uncertainty (then EI over the
        uncertainty is returned if it can be designed, with the reason saying so).
    """
    w = np.asarray(freqs, dtype=float)
    z = np.broadcast_to(np.asarray(zetas, dtype=float), w.shape).copy()
    u = np.broadcast_to(np.asarray(uncertainty, dtype=float), w.shape).copy()
    if not np.all(np.isfinite(u) & (u >= 0)):
        raise DesignError("uncertainty", u.tolist(), "finite relative half-widths >= 0")
    if robust is not None:
        check_choice("robust", robust, ROBUST_VARIANTS)
    half = float(max(np.max(u) * 1.5, EI_MIN_BAND))
    bands = {"zv": (-0.3, 0.5), "zvd": (-0.3, 0.5), "ei": (-half, half)}
    order = [robust] if robust else ["zv", "zvd", "ei"]
    ranges: dict[str, list[tuple[float, float]]] = {}
    times: dict[str, float] = {}
    for name in order:             # the last one tried stands if none covers
        dm = DesignSpec(tuple(w), tuple(z), name, None, bands[name]).modes()
        move = plan_move(dm, a_max, v_max, distance)
        stage = move.stage.profile
        rr = [insensitive_range(stage, float(wi), tol, float(zi)) for wi, zi in zip(w, z,
                                                                                    strict=True)]
        ranges[name] = [(r.lo, r.hi) for r in rr]
        times[name] = float(move.T)
        covers = all(r.lo <= -ui and r.hi >= ui for r, ui in zip(rr, u, strict=True))
        if covers or robust:
            break
    worst = float(np.max(u)) if u.size else 0.0
    if robust:
        reason = f"{name} as asked"
    elif covers:
        reason = (f"{name}: its {tol:.0%} insensitive range covers every mode's uncertainty "
                  f"(worst +-{worst:.3%})")
    else:
        reason = (f"no variant's {tol:.0%} insensitive range covers +-{worst:.3%}: EI over it "
                  "is the most robust tried; identify on a longer or cleaner record")
    return DesignChoice(name, bands[name], move, w, z, u, ranges, times, reason)


def left_ratio(move: Move, excitation: Profile, freqs: ArrayLike,
               zetas: ArrayLike) -> FloatArray:
    """Per mode: the free oscillation ``move`` leaves over what ``excitation`` left (p = 1).

    Parameters
    ----------
    move : Move
        The designed move (from rest; the whole move).
    excitation : Profile
        The excitation (from rest).
    freqs, zetas : array_like
        Every identified mode, rad/s, damping ratios.

    Returns
    -------
    ndarray
        Amplitude ratios (0 where the excitation left nothing: nothing to scale).
    """
    a = move.state_after(freqs, zetas).amplitude
    b = modal_state(excitation, freqs, zetas).amplitude
    return np.where(b > 0, a / np.where(b > 0, b, 1.0), 0.0)


def design_for_modes(amplitudes: ArrayLike, freqs: ArrayLike, zetas: ArrayLike,
                     uncertainty: ArrayLike, excitation: Profile, a_max: float, v_max: float,
                     distance: float, tol: float = 0.05, robust: str | None = None,
                     min_share: float = 0.02, max_modes: int | None = None,
                     noise: ArrayLike | None = None
                     ) -> tuple[np.ndarray, DesignChoice, Prediction]:
    """The modes to design for and the design: of the credible ones (:func:`credible_modes`),
    :func:`select_modes`, then the modes a design without them would leave too much of (the
    module docstring, step 1).

    Parameters
    ----------
    amplitudes : array_like
        (signals, modes): each mode's amplitude in each signal after the excitation.
    freqs, zetas, uncertainty : array_like
        Every mode's frequency (rad/s), damping ratio and relative half-width.
    excitation : Profile
        The move that left ``amplitudes``.
    a_max, v_max, distance, tol, robust
        As :func:`choose_design`.
    min_share, max_modes
        As :func:`select_modes` (``max_modes`` caps the additions too).
    noise : array_like, optional
        Per signal: the record's noise rms, the least residual the rule asks for [0].

    Returns
    -------
    (ndarray, DesignChoice, Prediction)
        The modes designed for (indices of ``freqs``), the choice, and what it is predicted
        to leave (``per_mode`` over the credible modes, in their order).

    Raises
    ------
    DesignError
        As :func:`select_modes` and :func:`choose_design`.
    """
    amp = np.atleast_2d(np.asarray(amplitudes, dtype=float))
    w, z = np.asarray(freqs, dtype=float), np.asarray(zetas, dtype=float)
    u = np.asarray(uncertainty, dtype=float)
    ok = credible_modes(z, u)
    if not ok.any():
        raise DesignError("modes", f"{w.size} identified, none credible", f"a mode known to "
                          f"+-{CREDIBLE_U:.0%} with zeta < {CREDIBLE_ZETA:g}")
    idx = np.flatnonzero(ok)
    amp, w, z, u = amp[:, idx], w[idx], z[idx], u[idx]
    floor = np.zeros(amp.shape[0]) if noise is None else \
        np.broadcast_to(np.asarray(noise, dtype=float), amp.shape[:1])
    keep, choice, pred = _design(amp, w, z, u, excitation, a_max, v_max, distance, tol, robust,
                                 min_share, max_modes, floor)
    return idx[keep], choice, replace(pred, modes=idx)


def credible_modes(zetas: ArrayLike, uncertainty: ArrayLike) -> np.ndarray:
    """Which identified modes are modes (:data:`CREDIBLE_U`, :data:`CREDIBLE_ZETA`).

    Parameters
    ----------
    zetas, uncertainty : array_like
        Damping ratios and relative 90 % half-widths.

    Returns
    -------
    ndarray of bool
    """
    z, u = np.asarray(zetas, dtype=float), np.asarray(uncertainty, dtype=float)
    return (u <= CREDIBLE_U) & (z < CREDIBLE_ZETA)


def _design(amp: FloatArray, w: FloatArray, z: FloatArray, u: FloatArray,
            excitation: Profile, a_max: float, v_max: float, distance: float, tol: float,
            robust: str | None, min_share: float, max_modes: int | None, noise: FloatArray
            ) -> tuple[np.ndarray, DesignChoice, Prediction]:
    keep = select_modes(amp, min_share, max_modes)
    amp = np.abs(amp)
    before = np.sqrt(np.sum(amp**2, axis=1))
    left_by = modal_state(excitation, w, z).amplitude
    scale = np.where(left_by > 0, 1.0 / np.where(left_by > 0, left_by, 1.0), 0.0)
    reference = np.sum(amp * (modal_state(torb(a_max, v_max, distance).profile, w, z).amplitude
                              * scale)[None, :], axis=1)
    allowed = np.maximum(STILL_FRACTION * reference, noise)
    cap = w.size if max_modes is None else max_modes
    while True:
        choice = choose_design(w[keep], z[keep], u[keep], a_max, v_max, distance, tol, robust)
        part = amp * left_ratio(choice.move, excitation, w, z)[None, :]
        left = np.sum(part, axis=1)
        red = 1.0 - np.sqrt(np.sum(part**2, axis=1)) / np.where(before > 0, before, 1.0)
        met = bool(np.all(left <= allowed))
        # a mode known to worse than ADD_MAX_U is not added: no shaping follows it, and its
        # interval would widen every mode's (EI's band is the widest uncertainty)
        out = np.setdiff1d(np.flatnonzero(u <= ADD_MAX_U), keep)
        if met or keep.size >= cap or out.size == 0:
            return keep, choice, Prediction(red, left, reference, allowed, part, met)
        worst = int(np.argmax(left / np.where(allowed > 0, allowed, np.finfo(float).tiny)))
        keep = np.sort(np.append(keep, out[np.argmax(part[worst, out])]))
