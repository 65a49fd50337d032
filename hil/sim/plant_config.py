"""Which crane the drive simulates: one definition shared by msic-drive and the bridge.

The drive and the bridge's offline prediction must use the same plant, so both
build it here from the same options: the crane simulator's modal model of a
:class:`msic.plant.model.spec.PlantSpec` (the paper's Table 1 by default, ``n_slosh``
sloshing modes, modal damping ``zeta``; ``msic-hil stream`` gives it the ratios of the
crane its table was designed for), or a stand-in from bare frequencies.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from msic.errors import InputError
from msic.io.spec import parse_floats
from msic.plant.model.spec import PlantSpec
from msic.studies.options import crane_items
from msic.studies.options import plant_options as _shared_plant_options
from msic_hil.sim.plant_stepper import ModalPlant

__all__ = ["PlantConfig", "config_from_options", "plant_options", "stream_plant_options"]


@dataclass(frozen=True)
class PlantConfig(PlantSpec):
    """The simulated crane (a :class:`~msic.plant.model.spec.PlantSpec`: CraneParams overrides or
    ratios, sloshing modes, damping), or bare modes."""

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
            ``crane`` overrides (or ratios) together with ``freqs``.
        MsicError
            What the crane model refuses (e.g. a parameter out of range).
        """
        if self.freqs is not None:
            if self.crane or self.ratios is not None:
                raise InputError("crane", dict(self.crane) if self.ratios is None else self.ratios,
                                 "not together with freqs")
            return ModalPlant.from_freqs(self.freqs, self.zeta)
        model = self.model()
        return ModalPlant(model.freqs, model.zetas, model.p, model.theta, model.eta_rel,
                          np.zeros_like(model.freqs), np.zeros_like(model.freqs), "crane")

    def to_dict(self) -> dict[str, Any]:
        """The configuration as JSON-ready values.

        Returns
        -------
        dict
            ``crane``, ``n_slosh``, ``zeta`` (:meth:`PlantSpec.to_dict`), ``freqs``.
        """
        return {**super().to_dict(),
                "freqs": None if self.freqs is None else list(self.freqs)}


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
    return PlantConfig(crane_items(crane), n_slosh,
                       None if zeta is None else parse_floats("zeta", zeta),
                       freqs=None if freqs is None else parse_floats("freqs", freqs))


_WORDING = {"n_slosh": "Sloshing modes of the simulated liquid.",
            "zeta": "Modal damping: one ratio or one per mode [0]."}
plant_options = _shared_plant_options(names=("crane", "n_slosh", "zeta", "freqs"),
                                      wording=_WORDING)
"""The plant's click options of msic-drive and msic-hil calibrate (declared in
:data:`msic.studies.options.PLANT_OPTIONS`)."""

stream_plant_options = _shared_plant_options(
    names=("crane", "n_slosh", "zeta", "freqs"),
    wording={**_WORDING, "crane": "Override a crane parameter (msic.plant.model.crane."
             "CraneParams, SI units), e.g. --crane h=0.03; repeatable. Default: the crane "
             "the table was designed for (its PLANT_ macros, else the ratios on its options "
             "line), else the paper's Table 1."})
"""The same options on ``msic-hil stream``, whose crane defaults to the table's own."""
