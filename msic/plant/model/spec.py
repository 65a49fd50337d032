"""Which crane: one specification of the plant that codegen, the HIL stream and calibrate share.

A :class:`PlantSpec` names the crane (:class:`msic.plant.model.crane.CraneParams`: overrides of
the paper's Table 1, or the paper's ratios h/W and l/H), how many sloshing modes its model
keeps and their modal damping.  :meth:`PlantSpec.params` is the crane,
:meth:`PlantSpec.model` its modal model (:func:`msic.plant.model.slosh_model.modal_model`, cut
to the lowest modes a designer models); the code generator's crane model
(``msic_codegen.spec.table_spec.PlantModes``) and the crane the virtual drive simulates
(``msic_hil.sim.plant_config.PlantConfig``) are both built from it.

Importing this module loads no scipy: the modal model is built when asked for.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from msic.errors import InputError
from msic.plant.model.crane import CraneParams

if TYPE_CHECKING:
    from msic.plant.model.slosh_model import ModalModel

__all__ = ["DEFAULT_H_OVER_W", "DEFAULT_L_OVER_H", "DEFAULT_N_SLOSH", "PlantSpec"]

DEFAULT_H_OVER_W = 0.1
"""The paper's nominal liquid depth ratio h/W (Table 1: h = 0.025 m in W = 0.25 m)."""
DEFAULT_L_OVER_H = 3.0
"""The paper's nominal link length ratio l/H (Table 1: l = 0.375 m, H = 0.125 m)."""
DEFAULT_N_SLOSH = 6
"""Sloshing modes the crane model keeps (swing + 6: what :mod:`msic.plant.model.simulate` uses)."""


@dataclass(frozen=True)
class PlantSpec:
    """The crane (CraneParams overrides, or the ratios h/W, l/H), its sloshing modes, damping.

    ``crane``: overrides of :class:`~msic.plant.model.crane.CraneParams` fields, e.g.
    ``(("h", 0.03),)`` (none: the paper's Table 1).  ``ratios`` (keyword only): (h/W,
    l/H), the liquid depth and link length as :meth:`CraneParams.from_ratios` sets them
    (then ``crane`` may override the other fields only).  ``n_slosh``: sloshing modes of
    the model.  ``zeta``: one modal damping ratio or one per mode (None: 0).

    Raises
    ------
    InputError
        ``h`` or ``l`` overridden together with ``ratios``.
    """

    crane: tuple[tuple[str, float], ...] = ()
    n_slosh: int = DEFAULT_N_SLOSH
    zeta: tuple[float, ...] | None = None
    ratios: tuple[float, float] | None = field(default=None, kw_only=True)

    def __post_init__(self) -> None:
        if self.ratios is not None:
            both = sorted({"h", "l"} & {k for k, _ in self.crane})
            if both:
                raise InputError("crane", dict(self.crane), f"no {' or '.join(both)} with "
                                 "the ratios h/W, l/H (they set h and l)")

    @classmethod
    def from_ratios(cls, h_over_w: float = DEFAULT_H_OVER_W,
                    l_over_h: float = DEFAULT_L_OVER_H, n_slosh: int = DEFAULT_N_SLOSH,
                    zeta: tuple[float, ...] | None = None) -> PlantSpec:
        """The crane of the paper's parametrization: Table 1 with h = (h/W) W, l = (l/H) H.

        Parameters
        ----------
        h_over_w, l_over_h : float
            The liquid depth and link length ratios (checked when the crane is built).
        n_slosh : int
            Sloshing modes of the model.
        zeta : tuple of float, optional
            Modal damping, one ratio or one per mode [0].

        Returns
        -------
        PlantSpec
        """
        return cls(n_slosh=n_slosh, zeta=zeta, ratios=(float(h_over_w), float(l_over_h)))

    def params(self) -> CraneParams:
        """The crane's physical parameters.

        Returns
        -------
        CraneParams
            Table 1 with the overrides (and the ratios' h and l).

        Raises
        ------
        DesignError
            An unknown field, a value the crane refuses, or a ratio out of
            :data:`msic.plant.model.crane.RATIOS`.
        """
        overrides = dict(self.crane)
        if self.ratios is None:
            return CraneParams().with_(**overrides)
        CraneParams().with_(**overrides)          # unknown fields named as with --crane
        return CraneParams.from_ratios(*self.ratios, **overrides)

    @property
    def h_over_w(self) -> float:
        """The liquid depth ratio h/W (the ratio given, else the crane's)."""
        if self.ratios is not None:
            return self.ratios[0]
        p = self.params()
        return p.h / p.W

    @property
    def l_over_h(self) -> float:
        """The link length ratio l/H (the ratio given, else the crane's)."""
        if self.ratios is not None:
            return self.ratios[1]
        p = self.params()
        return p.l / p.H

    def model(self, n_modes: int | None = None) -> ModalModel:
        """The crane's modal model (:func:`msic.plant.model.slosh_model.modal_model`).

        Parameters
        ----------
        n_modes : int, optional
            Keep the lowest this many modes (what a designer models) [all
            ``n_slosh + 1``].

        Returns
        -------
        ModalModel
            Its freqs (rad/s), zetas, participations, outputs.

        Raises
        ------
        DesignError
            What the crane model refuses (a parameter or ratio out of range, ``n_modes``
            not 1 .. ``n_slosh + 1``).
        """
        from msic.plant.model.slosh_model import modal_model  # scipy: only when built

        z = None if self.zeta is None else np.asarray(self.zeta)
        full = modal_model(self.params(), self.n_slosh, z)
        return full if n_modes is None else full.first(n_modes)

    def to_dict(self) -> dict[str, Any]:
        """The crane as JSON-ready values (``crane`` the overrides, the ratios' h and l in m).

        Returns
        -------
        dict
            ``crane``, ``n_slosh``, ``zeta``.
        """
        crane = dict(self.crane)
        if self.ratios is not None:
            p = self.params()
            crane.update(h=p.h, l=p.l)
        return {"crane": crane, "n_slosh": self.n_slosh,
                "zeta": None if self.zeta is None else list(self.zeta)}
