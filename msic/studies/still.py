"""Still on the whole model: how many of a model's modes a command is designed from.

The MSIC (the paper's Eq. 6-7) leaves every *designed* mode at rest; the load has them
all.  On the default crane, the paper's three modes leave 0.17 mm of wall elevation
ringing in sloshing modes 4-7 (1.8 % of what the rigid-body time-optimal move leaves),
while designing from all seven leaves nothing at +2.5 % of the maneuver time.  The rule
here (``--plant-modes auto``, the default of ``msic-codegen``):

    design from the fewest lowest modes ``n`` of the model whose command, as played,
    leaves a wall residual and a swing residual on *every* mode of the model of at most
    ``fraction`` (:data:`STILL_FRACTION`, 0.01 %) of the residuals the rigid-body
    time-optimal move (TORB: bang-coast-bang at ``a_max``, ``v_max``) leaves there.

The residuals are :func:`msic.plant.model.wall.wall_residual` (``sum_i |eta_i| A_i``, the
supremum of the free |eta| after the move for undamped modes).  ``n`` only grows: each
extra mode costs a little time (a longer acceleration stage), so the first ``n`` that meets
the rule is the shortest still command of this family.  Where no ``n`` meets it (every
mode designed leaves nothing, so this is a rule a model can fail only when some of its
modes cannot be designed from, e.g. above the drive's Nyquist frequency), the largest
designable ``n`` is taken and the result says the rule was not met.

Vocabulary: ``n`` designed modes (the model's lowest), ``fraction``, the *reference* (the
rigid-body time-optimal move's residuals), *left out* (the modes not designed from, each
with the wall and swing residual it keeps).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from msic.errors import InputError

if TYPE_CHECKING:
    from msic.core.design import DesignModes
    from msic.core.profile import Profile
    from msic.plant.model.slosh_model import ModalModel

__all__ = ["STILL_FRACTION", "STILL_RULE", "LeftOut", "ModeChoice", "choose_modes",
           "choose_on_grid"]

STILL_FRACTION = 1e-4
"""The residual allowed on the whole model, as a fraction of the rigid-body time-optimal
move's (wall and swing each)."""

STILL_RULE = ("the fewest lowest modes whose move leaves at most {pct:g} % of the rigid-body "
              "time-optimal move's wall and swing residual on every mode of the model")
"""The rule in words (help texts and headers format it with ``pct``)."""


@dataclass(frozen=True)
class LeftOut:
    """A mode the command is not designed from, and what it keeps ringing after the move."""

    index: int
    """0-based mode of the model (0 is the swing on the crane)."""
    freq: float
    """rad/s."""
    wall_m: float
    swing_rad: float


@dataclass(frozen=True)
class ModeChoice:
    """The modes a command is designed from, by :func:`choose_modes`."""

    n_modes: int
    """Designed from the model's lowest ``n_modes``."""
    n_model: int
    """Modes of the model the residuals are on."""
    met: bool
    """The rule holds (False only where the modes it needs cannot be designed from)."""
    fraction: float
    wall_residual_m: float
    """On every mode of the model, for the chosen command."""
    swing_residual_rad: float
    reference_wall_m: float
    """The rigid-body time-optimal move's, on the same model."""
    reference_swing_rad: float
    left_out: tuple[LeftOut, ...]
    tried: tuple[tuple[int, float, float], ...]
    """``(n, wall m, swing rad)`` of each designable ``n`` looked at, in order."""

    def rule(self) -> str:
        """The rule, in words, with this choice's fraction."""
        return STILL_RULE.format(pct=100 * self.fraction)

    def lines(self, owner: str = "the crane model") -> list[str]:
        """The choice in words, one line each: the rule, what is left, each mode left out.

        Parameters
        ----------
        owner : str
            Whose modes (``the crane model``, ``the plant``).

        Returns
        -------
        list of str
        """
        out = [f"designed from the lowest {self.n_modes} of {owner}'s {self.n_model} modes: "
               f"{self.rule()}" + ("" if self.met else " (not met by this table)"),
               f"left after the move, all {self.n_model} modes: wall "
               f"{self.wall_residual_m:.3g} m, swing {self.swing_residual_rad:.3g} rad (the "
               f"rigid-body move: {self.reference_wall_m:.3g} m, "
               f"{self.reference_swing_rad:.3g} rad)"]
        return out + [f"not designed from: {m.freq:.6g} rad/s, leaves wall {m.wall_m:.3g} m, "
                      f"swing {m.swing_rad:.3g} rad" for m in self.left_out]

    def to_json(self) -> dict[str, Any]:
        """The ``mode_choice`` object of the ``--json`` summaries."""
        return {"rule": self.rule(), "fraction": self.fraction, "n_modes": self.n_modes,
                "n_model": self.n_model, "met": self.met,
                "wall_residual_m": self.wall_residual_m,
                "swing_residual_rad": self.swing_residual_rad,
                "reference": "torb", "reference_wall_m": self.reference_wall_m,
                "reference_swing_rad": self.reference_swing_rad,
                "left_out": [{"mode": m.index + 1, "freq": m.freq, "wall_m": m.wall_m,
                              "swing_rad": m.swing_rad} for m in self.left_out],
                "tried": [{"n_modes": n, "wall_residual_m": w, "swing_residual_rad": s}
                          for n, w, s in self.tried]}


def choose_modes(model: ModalModel, played_of: Callable[[int], Profile],
                 reference: Callable[[], Profile], fraction: float = STILL_FRACTION
                 ) -> ModeChoice:
    """The fewest lowest modes of ``model`` whose command is still on all of it (module rule).

    Parameters
    ----------
    model : ModalModel
        The plant with every mode the residual is judged on (the crane model in full).
    played_of : callable
        ``n -> Profile``: the command designed from the lowest ``n`` modes as the drive plays
        it; raises :class:`~msic.errors.MsicError` where it cannot be designed from ``n``
        modes.  Failures before the first design that succeeds are skipped (a ``--zvd-modes``
        index beyond ``n``); the first failure after one ends the search (a mode above the
        Nyquist frequency: no larger ``n`` can be designed either).
    reference : callable
        ``() -> Profile``: the rigid-body time-optimal move, played the same way (asked for
        only once a command could be designed, so limits the designer refuses are refused
        with its own error first).
    fraction : float
        The rule's fraction, in (0, 1).

    Returns
    -------
    ModeChoice

    Raises
    ------
    InputError
        ``fraction`` outside (0, 1).
    MsicError
        No ``n`` can be designed at all: the error of the first one tried.
    """
    from msic.errors import MsicError
    from msic.plant.model.wall import mode_residuals  # scipy, via the crane model

    if not 0.0 < fraction < 1.0:
        raise InputError("fraction", fraction, "a fraction in (0, 1)")
    tried: list[tuple[int, float, float]] = []
    best: tuple[int, Any, Any] | None = None
    first_error: MsicError | None = None
    ref_wall = ref_swing = 0.0
    for n in range(1, model.n_modes + 1):
        try:
            played = played_of(n)
        except MsicError as exc:
            if best is not None:
                break
            first_error = first_error or exc
            continue
        if best is None:
            ref_eta, ref_theta = mode_residuals(model, reference())
            ref_wall, ref_swing = float(ref_eta.sum()), float(ref_theta.sum())
        eta, theta = mode_residuals(model, played)
        tried.append((n, float(eta.sum()), float(theta.sum())))
        best = (n, eta, theta)
        if eta.sum() <= fraction * ref_wall and theta.sum() <= fraction * ref_swing:
            break
    if best is None:
        assert first_error is not None
        raise first_error
    n, eta, theta = best
    met = bool(eta.sum() <= fraction * ref_wall and theta.sum() <= fraction * ref_swing)
    left = tuple(LeftOut(i, float(model.freqs[i]), float(eta[i]), float(theta[i]))
                 for i in range(n, model.n_modes))
    return ModeChoice(n, model.n_modes, met, fraction, float(eta.sum()), float(theta.sum()),
                      ref_wall, ref_swing, left, tuple(tried))


def choose_on_grid(model: ModalModel, a_max: float, v_max: float, distance: float,
                   rate: float, modes_of: Callable[[int], DesignModes] | None = None,
                   fraction: float = STILL_FRACTION) -> ModeChoice:
    """:func:`choose_modes` for the tick-exact MSIC move at ``rate`` (what a drive plays).

    Each candidate is the MSIC of the model's lowest ``n`` modes
    (:func:`msic.grid.quantize.quantize_exact`: whole-tick steps and cruise, ending at
    ``distance``); the reference is TORB sampled at the same rate.  A mode above the
    rate's Nyquist frequency cannot be designed from (it ends the search).

    Parameters
    ----------
    model : ModalModel
        The plant with every mode the residual is judged on.
    a_max, v_max, distance : float
        The move: m/s^2, m/s, m.
    rate : float
        Ticks per second.
    modes_of : callable or None
        ``n -> DesignModes`` of the lowest ``n`` modes (a robust variant's); default the
        plain MSIC (the paper's Eq. 6-7) of the model's frequencies and damping.
    fraction : float
        The rule's fraction.

    Returns
    -------
    ModeChoice

    Raises
    ------
    MsicError
        As :func:`choose_modes`, the designer's own errors for limits it refuses.
    """
    import numpy as np

    from msic.baselines.torb import torb
    from msic.core.design import design_modes
    from msic.core.move import plan_move
    from msic.grid.playback import sampled_profile
    from msic.grid.quantize import quantize_exact
    from msic.grid.tick_timing import check_nyquist

    f, z = np.asarray(model.freqs, float), np.asarray(model.zetas, float)

    def played_of(n: int) -> Profile:
        dm = modes_of(n) if modes_of is not None else design_modes(f[:n], z[:n])
        check_nyquist(rate, dm.freqs)
        # as the tick-exact generator does it, so a move it refuses is refused the same way
        ref = plan_move(dm, a_max, v_max, distance)
        return quantize_exact(dm, rate, a_max, v_max, distance, reference=ref).profile

    def reference() -> Profile:
        return sampled_profile(torb(a_max, v_max, distance).profile, rate)

    return choose_modes(model, played_of, reference, fraction)
