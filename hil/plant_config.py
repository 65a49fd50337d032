"""Which crane the drive simulates: one definition shared by msic-drive and the bridge.

The drive and the bridge's offline prediction must use the same plant, so both
build it here from the same options: the crane simulator's modal model of
``CraneParams`` (the paper's Table 1 by default, ``n_slosh`` sloshing modes,
modal damping ``zeta``), or a stand-in from bare frequencies.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import Any

import click
import numpy as np

from msic.errors import InputError
from msic.io.spec import parse_floats
from msic.plant.crane import CraneParams
from msic.plant.slosh_model import modal_model

from .plant_stepper import ModalPlant

__all__ = ["PlantConfig", "config_from_options", "parse_crane", "plant_options"]


@dataclass(frozen=True)
class PlantConfig:
    """The simulated crane: CraneParams overrides, sloshing modes, damping, or bare modes."""

    crane: tuple[tuple[str, float], ...] = ()
    """Overrides of CraneParams fields, e.g. (("h", 0.03),)."""
    n_slosh: int = 6
    zeta: tuple[float, ...] | None = None
    freqs: tuple[float, ...] | None = None
    """Bare modes instead of the crane (stand-in plant: p = 1)."""

    def build(self) -> ModalPlant:
        """The modal plant (modes in rad/s, participation p, swing / elevation outputs).

        Returns
        -------
        ModalPlant
            The crane simulator's modal model, or the stand-in of bare ``freqs``.

        Raises
        ------
        InputError
            ``crane`` overrides together with ``freqs``.
        MsicError
            What the crane model refuses (e.g. a parameter out of range).
        """
        if self.freqs is not None:
            if self.crane:
                raise InputError("crane", dict(self.crane), "not together with freqs")
            return ModalPlant.from_freqs(self.freqs, self.zeta)
        prm = CraneParams().with_(**dict(self.crane))
        z = None if self.zeta is None else np.asarray(self.zeta)
        model = modal_model(prm, self.n_slosh, z)
        return ModalPlant(model.freqs, model.zetas, model.p, model.theta, model.eta_rel,
                          np.zeros_like(model.freqs), np.zeros_like(model.freqs), "crane")

    def to_dict(self) -> dict[str, Any]:
        """The configuration as JSON-ready values."""
        return {"crane": dict(self.crane), "n_slosh": self.n_slosh,
                "zeta": None if self.zeta is None else list(self.zeta),
                "freqs": None if self.freqs is None else list(self.freqs)}


def parse_crane(items: Sequence[str]) -> tuple[tuple[str, float], ...]:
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


def config_from_options(crane: Sequence[str], n_slosh: int, zeta: str | None,
                        freqs: str | None) -> PlantConfig:
    """The plant the shared click options (:func:`plant_options`) describe.

    Parameters
    ----------
    crane : sequence of str
        ``--crane`` items.
    n_slosh : int
        Sloshing modes.
    zeta, freqs : str, optional
        Comma-separated damping ratios / modes in rad/s.

    Returns
    -------
    PlantConfig
        The configuration (built by :meth:`PlantConfig.build`).

    Raises
    ------
    InputError
        An item or list that does not parse.
    """
    return PlantConfig(parse_crane(crane), n_slosh,
                       None if zeta is None else parse_floats("zeta", zeta),
                       None if freqs is None else parse_floats("freqs", freqs))


def plant_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """The plant's click options, identical on msic-drive and msic-hil."""
    opts = [
        click.option("--crane", multiple=True, metavar="KEY=VALUE",
                     help="Override a crane parameter (msic.plant.crane.CraneParams, SI units), "
                          "e.g. --crane h=0.03; repeatable. Default: the paper's Table 1."),
        click.option("--n-slosh", type=int, default=6, show_default=True,
                     help="Sloshing modes of the simulated liquid."),
        click.option("--zeta", default=None,
                     help="Modal damping: one ratio or one per mode [0]."),
        click.option("--freqs", default=None,
                     help="Simulate bare modes (rad/s, p = 1) instead of the crane."),
    ]
    for opt in reversed(opts):
        f = opt(f)
    return f
