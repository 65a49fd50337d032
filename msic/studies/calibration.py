"""From identified modes to a design: which modes, and which robust variant for their error.

Input shaping's rule of thumb (Singhose; the paper's section 4.4): a shaper is as
good as the frequencies it is designed for, so the variant must be robust over
the frequencies' uncertainty.  Here that is decided by the paper's own measure,
the insensitive range at a residual tolerance (5 %: the sensitivity curve of
section 4.4 / Figure 13, :func:`msic.core.robust.insensitive_range`), computed
for each candidate's fastest move:

1. the modes designed for: those carrying at least ``min_share`` of the
   strongest mode's amplitude in some signal (the paper designs for the swing and
   the first sloshing modes; a mode a sensor barely sees adds steps and time
   for nothing), at most ``max_modes``, the strongest kept; then every mode
   left out is checked against the move designed without it: its residual after
   that move is predicted from what the excitation left of it (Eq. 4-5, p = 1
   both: the ratio needs no gain), and while some signal's predicted reduction
   is below :data:`PREDICTED_REDUCTION` the mode contributing most (of those known
   to :data:`ADD_MAX_U`) is added (a weak mode after the excitation can be a
   strong one after a move whose steps happen to excite it: seen, 6.9x, in a
   crane's third mode);
2. the variant: the first of ZV (Eq. 6-7), ZVD (Eq. 12-13) and EI (section
   4.4.2, its band the uncertainty itself) whose insensitive range covers
   every designed mode's interval ``w (1 +- u)``; ZV is the fastest, so it is
   chosen whenever the modes are known well enough for it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from msic.core.modal import modal_state
from msic.core.move import Move, plan_move
from msic.core.profile import Profile
from msic.core.robust import ROBUST_VARIANTS, insensitive_range
from msic.errors import DesignError, check_choice
from msic.io.spec import DesignSpec
from msic.types import FloatArray

__all__ = ["ADD_MAX_U", "CREDIBLE_U", "CREDIBLE_ZETA", "EI_MIN_BAND", "PREDICTED_REDUCTION",
           "DesignChoice", "choose_design", "credible_modes", "design_for_modes", "left_ratio",
           "select_modes"]

CREDIBLE_U, CREDIBLE_ZETA = 0.3, 0.5
"""A mode known to worse than +-30 % (90 %), or damped beyond zeta 0.5, is not one to design
for or to cancel: a noise realization's artefact (seen: 3.96 rad/s, zeta 0.99, +-256 %, beside a
3.33 rad/s swing; cancelling it left the load swinging)."""
ADD_MAX_U = 0.05
"""A left-out mode is added only when its relative 90 % half-width is at most this."""
PREDICTED_REDUCTION = 0.95
"""Modes left out are added while the design's predicted reduction in some signal is below
this (the paper's Table 2 asks 85 %: the margin is for what the prediction leaves out)."""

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


def select_modes(amplitudes: ArrayLike, min_share: float = 0.02,
                 max_modes: int = 4) -> np.ndarray:
    """Indices (ascending) of the modes worth designing for.

    Parameters
    ----------
    amplitudes : array_like
        (signals, modes) amplitudes as identified.
    min_share : float
        Least share of the strongest mode's amplitude in some signal.
    max_modes : int
        Most modes kept (the strongest).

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
    if isinstance(max_modes, bool) or not isinstance(max_modes, int) or max_modes < 1:
        raise DesignError("max_modes", max_modes, "a positive integer")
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
                     min_share: float = 0.02, max_modes: int = 4
                     ) -> tuple[np.ndarray, DesignChoice, FloatArray]:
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

    Returns
    -------
    (ndarray, DesignChoice, ndarray)
        The modes designed for, the choice, and each signal's predicted reduction of the
        modes' residual (1 - after / after the excitation, in rms over the modes).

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
    keep, choice, red = _design(amp, w, z, u, excitation, a_max, v_max, distance, tol, robust,
                                min_share, max_modes)
    return idx[keep], choice, red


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
            robust: str | None, min_share: float, max_modes: int
            ) -> tuple[np.ndarray, DesignChoice, FloatArray]:
    keep = select_modes(amp, min_share, max_modes)
    before = np.sqrt(np.sum(amp**2, axis=1))
    while True:
        choice = choose_design(w[keep], z[keep], u[keep], a_max, v_max, distance, tol, robust)
        part = amp * left_ratio(choice.move, excitation, w, z)[None, :]
        red = 1.0 - np.sqrt(np.sum(part**2, axis=1)) / np.where(before > 0, before, 1.0)
        # a mode known to worse than ADD_MAX_U is not added: no shaping follows it, and its
        # interval would widen every mode's (EI's band is the widest uncertainty)
        out = np.setdiff1d(np.flatnonzero(u <= ADD_MAX_U), keep)
        if np.min(red) >= PREDICTED_REDUCTION or keep.size >= max_modes or out.size == 0:
            return keep, choice, red
        worst = int(np.argmin(red))
        keep = np.sort(np.append(keep, out[np.argmax(part[worst, out])]))
