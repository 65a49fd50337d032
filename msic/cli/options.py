"""The option sets the ``msic`` commands share, declared once.

- :func:`plant_options`: the crane plant of :mod:`msic.plant.crane` and its
  modal model (:mod:`msic.plant.slosh_model`): liquid depth ``h``, link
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
from typing import TYPE_CHECKING, Any

import click

from msic.core.nominal import NOMINAL_A_MAX, NOMINAL_DISTANCE, NOMINAL_V_MAX
from msic.io.spec import parse_floats
from msic.plant.crane import CraneParams

if TYPE_CHECKING:
    from msic.plant.slosh_model import ModalModel

__all__ = ["MOVE_OPTIONS", "PLANT_OPTIONS", "float_list", "move_options", "plant_from_options",
           "plant_options"]

Decorator = Callable[[Callable[..., Any]], Callable[..., Any]]
_CRANE = CraneParams()

PLANT_OPTIONS: tuple[tuple[tuple[str, ...], dict[str, Any]], ...] = (
    (("--h", "h"), {"type": float, "default": _CRANE.h, "show_default": True,
                    "help": "Liquid depth h, m."}),
    (("--l", "l_link"), {"type": float, "default": _CRANE.l, "show_default": True,
                         "help": "Link length l (hinge to the container's rim), m."}),
    (("--n-slosh", "n_slosh"), {"type": int, "default": 6, "show_default": True,
                                "help": "Sloshing modes in the plant model."}),
    (("--zeta", "zeta"), {"default": None,
                          "help": "Plant modal damping: one ratio or one per mode [0]."}),
    (("--design-modes", "design_modes"), {"type": int, "default": 3, "show_default": True,
                                          "help": "Lowest plant modes the MSIC is designed "
                                                  "from."}),
)
"""(declarations, click keywords) of the plant options, in help order."""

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
                wording: Mapping[str, str] | None) -> Decorator:
    words = dict(wording or {})
    unknown = set(words) - {decls[-1] for decls, _ in specs}
    if unknown:                       # a typo would silently keep the default wording
        raise KeyError(f"no such option: {sorted(unknown)[0]}")

    def decorate(fn: Callable[..., Any]) -> Callable[..., Any]:
        for decls, kw in reversed(specs):
            fn = click.option(*decls, **{**kw, "help": words.get(decls[-1], kw["help"])})(fn)
        return fn

    return decorate


def plant_options(wording: Mapping[str, str] | None = None) -> Decorator:
    """The plant options ``--h --l --n-slosh --zeta --design-modes`` (module docstring).

    Parameters
    ----------
    wording : mapping, optional
        Help text per parameter name (``h``, ``l_link``, ``n_slosh``, ``zeta``,
        ``design_modes``) where a command words it differently.

    Returns
    -------
    decorator
        Adds the options to a click command, in help order.

    Raises
    ------
    KeyError
        ``wording`` names a parameter that is not a plant option.
    """
    return _option_set(PLANT_OPTIONS, wording)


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
        :func:`msic.plant.slosh_model.modal_model` of the crane.

    Raises
    ------
    MsicError
        A parameter out of range (:class:`~msic.plant.crane.CraneParams`,
        :func:`~msic.plant.slosh_model.modal_model`) or ``zeta`` not numbers.
    """
    from msic.plant.slosh_model import modal_model

    prm = CraneParams(h=h, l=l_link)
    z = float_list("zeta", zeta)
    return modal_model(prm, n_slosh, None if z is None else (z[0] if len(z) == 1 else z))
