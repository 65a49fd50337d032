"""Rest-to-rest jib commands to simulate: TORB, a designed MSIC, or one read from JSON.

A :class:`Command` is a whole move's acceleration profile, its length T and where
it came from: TORB's bang-coast-bang (section 4.1), the fastest (or a given-length)
MSIC planned from the plant's lowest modes (Eq. 2, the move of section 2.2), or
:func:`command_from_json`'s rebuild of ``msic design --json`` output (or a generic
profile), which raises :class:`msic.errors.DesignError` on bad input.  Reading the
file is the CLI's job.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from msic.core.profile import Profile, cruise_profile
from msic.errors import DesignError
from msic.plant.model.slosh_model import ModalModel

__all__ = ["A_LIMIT", "Command", "T_LIMIT", "command_from_json", "msic_command", "torb_command"]


@dataclass(frozen=True)
class Command:
    """A rest-to-rest jib command: the whole profile, its length and where it came from."""

    label: str
    profile: Profile
    T: float
    tau_a: float | None = None
    m: int | None = None


def torb_command(a_max: float = 1.0, v_max: float = 0.4, distance: float = 1.5) -> Command:
    """TORB (section 4.1) as a command.

    Parameters
    ----------
    a_max, v_max, distance : float
        m/s^2, m/s, m.

    Returns
    -------
    Command
    """
    from msic.baselines.torb import torb

    tb = torb(a_max, v_max, distance)
    return Command("TORB", tb.profile, tb.T, tb.tau_a, 1)


def msic_command(model: ModalModel, design_modes: int = 3, a_max: float = 1.0,
                 v_max: float = 0.4, distance: float = 1.5, tau_a: float | None = None,
                 zvd_modes: Sequence[int] | None = None,
                 virtual: Sequence[float] | None = None, label: str | None = None) -> Command:
    """The fastest (or given-length) MSIC move designed from the plant's lowest modes.

    Parameters
    ----------
    model : ModalModel
        The plant; the MSIC is designed from its lowest ``design_modes`` modes.
    design_modes : int
    a_max, v_max, distance : float
        m/s^2, m/s (v_f), m.
    tau_a : float, optional
        Stage length, s [fastest].
    zvd_modes, virtual : optional
        As for :func:`msic.core.design.design_modes`.
    label : str, optional
        The command's name [``MSIC-ZV``, ``MSIC-ZVD`` or ``MSIC-EI``].

    Returns
    -------
    Command

    Raises
    ------
    MsicError
        No MSIC for these limits.
    """
    from msic.core.move import plan_move

    sub = model.first(design_modes)
    mv = plan_move(sub.freqs, a_max, v_max, distance, zetas=sub.zetas, tau_a=tau_a,
                   zvd_modes=list(zvd_modes) if zvd_modes else None,
                   virtual=list(virtual) if virtual else None)
    kind = "ZVD" if zvd_modes else ("EI" if virtual else "ZV")
    return Command(label or f"MSIC-{kind}", mv.profile, mv.T, mv.tau_a, mv.stage.m)


A_LIMIT = 1e3
"""m/s^2: the largest command acceleration simulated (100 g; beyond, the linear crane model
means nothing and the figures overflow)."""
T_LIMIT = 1e5
"""s: the longest command simulated."""


def _bounded(cmd: Command, source: str) -> Command:
    a_pk = float(np.max(np.abs(cmd.profile.a))) if cmd.profile.a.size else 0.0
    if not a_pk <= A_LIMIT:          # NaN fails too
        raise DesignError(source, f"|a| up to {a_pk:g} m/s^2", f"accelerations up to "
                          f"{A_LIMIT:g} m/s^2")
    if not cmd.T <= T_LIMIT:
        raise DesignError(source, f"{cmd.T:g} s long", f"a command up to {T_LIMIT:g} s")
    return cmd


def command_from_json(data: Any, source: str = "command") -> Command:
    """A command from ``msic design --json`` output, or a generic {"t": edges, "a": values}.

    A design: the acceleration steps ``steps`` (t, a), ``tau_a``, then a cruise
    to ``T - tau_a`` at ``v_cruise`` and the negated steps (section 2.2).

    Parameters
    ----------
    data : object
        Parsed JSON.
    source : str
        The parameter named in errors.

    Returns
    -------
    Command

    Raises
    ------
    DesignError
        Not a command, or one beyond the limits ``A_LIMIT`` / ``T_LIMIT``.
    """
    if not isinstance(data, dict):
        raise DesignError(source, type(data).__name__, "a JSON object")
    try:
        if "steps" in data:
            steps = data["steps"]
            times = np.array([float(s["t"]) for s in steps])
            amps = np.array([float(s["a"]) for s in steps])
            tau_a, T = float(data["tau_a"]), float(data["T"])
            if times.size == 0:
                raise DesignError(source, "no steps", "at least one step")
            stage = Profile(np.append(times, tau_a), amps)
            tau_c = T - 2 * tau_a
            if tau_c < -1e-9:
                raise DesignError(source, f"T={T:g} s, tau_a={tau_a:g} s", "T >= 2 tau_a")
            v = data.get("v_cruise")
            if v is not None and abs(stage.v_end - float(v)) > 1e-6 * max(abs(float(v)), 1e-9):
                raise DesignError(source, f"steps reach {stage.v_end:.6g} m/s",
                                  f"steps that reach v_cruise={float(v):.6g} m/s")
            down = Profile(np.append(times, tau_a), -amps)
            prof = stage.then(cruise_profile(max(tau_c, 0.0))).then(down)
            return _bounded(Command(f"design ({len(amps)} steps)", prof, prof.duration, tau_a,
                                    len(amps)), source)
        if "t" in data and "a" in data:
            prof = Profile(np.asarray(data["t"], dtype=float), np.asarray(data["a"], dtype=float))
            return _bounded(Command("profile", prof, prof.duration), source)
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, DesignError):
            raise
        raise DesignError(source, "malformed", "design JSON (tau_a, T, steps of {t, a}) or "
                          "{'t': [edges], 'a': [values]}", str(exc)) from None
    raise DesignError(source, "keys " + ",".join(sorted(map(str, data))),
                      "design JSON with 'steps', 'tau_a', 'T', or a profile with 't' and 'a'")
