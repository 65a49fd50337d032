"""The option sets every command line shares, declared once.

``msic``, ``msic-codegen`` and the HIL commands (``msic-drive``, ``msic-hil``) each pick
their set from here; it sits below :mod:`msic.cli` (it needs the crane, the nominal move
and the specification parsing), so a command line uses it without importing the ``msic``
commands.

- :func:`plant_options`: the crane plant of :mod:`msic.plant.model.crane` and its
  modal model (:mod:`msic.plant.model.slosh_model`): liquid depth ``h``, link
  length ``l``, ``n_slosh`` sloshing modes, modal damping ``zeta``, and
  ``design_modes``, how many of its lowest modes (rad/s) a command is designed
  from.  Defaults: the paper's Table 1 (h/W = 0.1, l/H = 3).
- :func:`move_options`: the move, ``a_max`` (m/s^2), ``v_max`` (the cruise
  velocity v_f, m/s) and the travel distance ``d`` (m); defaults: the paper's
  nominal case (:mod:`msic.core.nominal`).

Names, types and defaults live here only; a command may word the help of an
option its own way (``wording={"h": ...}``, keyed by the parameter name).
:func:`plant_from_options` turns the plant options into the modal model.
Nothing here imports the plant's numerics until a command runs.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import fields
from typing import TYPE_CHECKING, Any

import click

from msic.core.nominal import NOMINAL_A_MAX, NOMINAL_DISTANCE, NOMINAL_V_MAX
from msic.errors import InputError
from msic.io.spec import parse_floats
from msic.plant.model.crane import CraneParams

if TYPE_CHECKING:
    from msic.plant.model.slosh_model import ModalModel

__all__ = ["MOVE_OPTIONS", "MSIC_PLANT", "PLANT_OPTIONS", "ModeCount", "crane_items", "float_list",
           "move_options", "plant_from_options", "plant_options"]

Decorator = Callable[[Callable[..., Any]], Callable[..., Any]]
_CRANE = CraneParams()


class ModeCount(click.ParamType):
    """A number of modes (a whole number >= 1), or ``auto``: chosen by the command (None)."""

    name = "N|auto"

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> int | None:
        if value is None or isinstance(value, int) and not isinstance(value, bool):
            return value
        text = str(value).strip().lower()
        if text == "auto":
            return None
        try:
            return int(text)
        except ValueError:
            self.fail(f"{value!r} is neither a whole number of modes nor 'auto'", param, ctx)

PLANT_OPTIONS: dict[str, tuple[tuple[str, ...], dict[str, Any]]] = {
    "h": (("--h", "h"), {"type": float, "default": _CRANE.h, "show_default": True,
                         "help": "Liquid depth h, m."}),
    "l_link": (("--l", "l_link"), {"type": float, "default": _CRANE.l, "show_default": True,
                                   "help": "Link length l (hinge to the container's rim), m."}),
    "h_over_w": (("--h-over-w", "h_over_w"), {"type": float, "default": 0.1, "show_default": True,
                                              "help": "Liquid depth ratio h/W."}),
    "l_over_h": (("--l-over-h", "l_over_h"), {"type": float, "default": 3.0, "show_default": True,
                                              "help": "Link length ratio l/H."}),
    "crane": (("--crane", "crane"), {"multiple": True, "metavar": "KEY=VALUE",
                                     "help": "Override a crane parameter "
                                             "(msic.plant.model.crane.CraneParams, SI units), e.g. "
                                             "--crane h=0.03; repeatable. Default: the "
                                             "paper's Table 1."}),
    "n_slosh": (("--n-slosh", "n_slosh"), {"type": int, "default": 6, "show_default": True,
                                           "help": "Sloshing modes in the plant model."}),
    "zeta": (("--zeta", "zeta"), {"default": None,
                                  "help": "Plant modal damping: one ratio or one per mode [0]."}),
    "freqs": (("--freqs", "freqs"), {"default": None,
                                     "help": "Simulate bare modes (rad/s, p = 1) instead of "
                                             "the crane."}),
    "design_modes": (("--design-modes", "design_modes"),
                     {"type": ModeCount(), "default": 3, "show_default": True,
                      "help": "Lowest plant modes the MSIC is designed from."}),
    "plant_modes": (("--plant-modes", "plant_modes"),
                    {"type": ModeCount(), "default": "auto", "show_default": True,
                     "help": "How many of the crane model's lowest modes to use."}),
}
"""Every plant option of every command, declared once: (declarations, click keywords) by
parameter name.  The ``msic`` commands give the crane in metres (``--h``, ``--l``),
``msic-codegen`` as the paper's ratios (``--h-over-w``, ``--l-over-h``), the HIL
commands as ``--crane KEY=VALUE`` overrides; each picks its set from here."""

MSIC_PLANT = ("h", "l_link", "n_slosh", "zeta", "design_modes")
"""The set the ``msic`` commands take, in help order."""

MOVE_OPTIONS: tuple[tuple[tuple[str, ...], dict[str, Any]], ...] = (
    (("--a-max", "a_max"), {"type": float, "default": NOMINAL_A_MAX, "show_default": True,
                            "help": "m/s^2."}),
    (("--v-max", "v_max"), {"type": float, "default": NOMINAL_V_MAX, "show_default": True,
                            "help": "m/s."}),
    (("--distance", "distance"), {"type": float, "default": NOMINAL_DISTANCE,
                                  "show_default": True, "help": "m."}),
)
"""(declarations, click keywords) of the move options, in help order."""


def _option_set(specs: Sequence[tuple[tuple[str, ...], dict[str, Any]]],
                wording: Mapping[str, str] | None,
                defaults: Mapping[str, Any] | None = None) -> Decorator:
    words, values = dict(wording or {}), dict(defaults or {})
    unknown = (set(words) | set(values)) - {decls[-1] for decls, _ in specs}
    if unknown:                       # a typo would silently keep the default wording
        raise KeyError(f"no such option: {sorted(unknown)[0]}")

    def decorate(fn: Callable[..., Any]) -> Callable[..., Any]:
        for decls, kw in reversed(specs):
            name = decls[-1]
            extra = {"default": values[name]} if name in values else {}
            fn = click.option(*decls, **{**kw, **extra, "help": words.get(name, kw["help"])})(fn)
        return fn

    return decorate


def plant_options(wording: Mapping[str, str] | None = None,
                  names: Sequence[str] = MSIC_PLANT,
                  defaults: Mapping[str, Any] | None = None) -> Decorator:
    """Plant options from :data:`PLANT_OPTIONS` (default: ``--h --l --n-slosh --zeta
    --design-modes``, the ``msic`` commands' set).

    Parameters
    ----------
    wording : mapping, optional
        Help text per parameter name where a command words it differently.
    names : sequence of str
        Which options, in help order (keys of :data:`PLANT_OPTIONS`).
    defaults : mapping, optional
        A command's own default per parameter name.

    Returns
    -------
    decorator
        Adds the options to a click command, in help order.

    Raises
    ------
    KeyError
        ``names``, ``wording`` or ``defaults`` name a parameter that is not a plant option.
    """
    return _option_set([PLANT_OPTIONS[n] for n in names], wording, defaults)


def move_options(wording: Mapping[str, str] | None = None) -> Decorator:
    """The move options ``--a-max --v-max --distance`` (module docstring).

    Parameters
    ----------
    wording : mapping, optional
        Help text per parameter name (``a_max``, ``v_max``, ``distance``).

    Returns
    -------
    decorator
        Adds the options to a click command, in help order.

    Raises
    ------
    KeyError
        ``wording`` names a parameter that is not a move option.
    """
    return _option_set(MOVE_OPTIONS, wording)


def float_list(name: str, text: str | None) -> list[float] | None:
    """``text`` as a list of numbers, None passed through.

    Parameters
    ----------
    name : str
        The option's name, for the error message.
    text : str or None
        Comma-separated numbers.

    Returns
    -------
    list of float or None

    Raises
    ------
    InputError
        ``text`` is not comma-separated numbers (:func:`msic.io.spec.parse_floats`).
    """
    return None if text is None else list(parse_floats(name, text))


def plant_from_options(h: float, l_link: float, zeta: str | None, n_slosh: int) -> ModalModel:
    """The modal model the plant options describe.

    Parameters
    ----------
    h, l_link : float
        Liquid depth and link length, m (the other crane parameters: Table 1).
    zeta : str or None
        Modal damping: one ratio for every mode or one per mode (None: undamped).
    n_slosh : int
        Sloshing modes in the model.

    Returns
    -------
    ModalModel
        :func:`msic.plant.model.slosh_model.modal_model` of the crane.

    Raises
    ------
    MsicError
        A parameter out of range (:class:`~msic.plant.model.crane.CraneParams`,
        :func:`~msic.plant.model.slosh_model.modal_model`) or ``zeta`` not numbers.
    """
    from msic.plant.model.slosh_model import modal_model

    prm = CraneParams(h=h, l=l_link)
    z = float_list("zeta", zeta)
    return modal_model(prm, n_slosh, None if z is None else (z[0] if len(z) == 1 else z))


def crane_items(items: Sequence[str]) -> tuple[tuple[str, float], ...]:
    """``--crane KEY=VALUE`` items as (field, value) pairs of CraneParams.

    Parameters
    ----------
    items : sequence of str
        ``KEY=VALUE`` strings, SI units.

    Returns
    -------
    tuple of (str, float)
        The overrides, in order.

    Raises
    ------
    InputError
        No ``=``, an unknown field, or a value that is not a number.
    """
    names = [f.name for f in fields(CraneParams)]
    out = []
    for item in items:
        key, sep, val = item.partition("=")
        if not sep or key not in names:
            raise InputError("crane", item, "KEY=VALUE with KEY one of " + ", ".join(names))
        try:
            out.append((key, float(val)))
        except ValueError:
            raise InputError(f"crane {key}", val, "a number in SI units") from None
    return tuple(out)
