"""The bounds a drive table's design keeps, as the header records them (and its CRC covers).

- ``J_MAX``: the jerk limit, m/s^3 (``--j-max``);
- ``ETA_MAX``, ``THETA_MAX``: the wall elevation eta (relative to the container, m)
  and the swing theta (rad) at every tick of the move, on the designed modes of the
  crane model at ``PLANT_H_OVER_W``, ``PLANT_L_OVER_H`` (``--eta-max``,
  ``--theta-max``; :mod:`msic.grid.optimal_spill`), which the validator rebuilds to
  play the table through.

A table without a bound records none of them, so its header and CRC do not change
(:func:`msic_codegen.spec.table.bound_items` lists those it records).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from msic.errors import InputError, check_positive
from msic_codegen.spec.choices import quantize_mode
from msic_codegen.spec.table import DriveTable, replace_table

if TYPE_CHECKING:
    from msic.grid.optimal import SpillBound

__all__ = ["check_bounds", "spill_of", "with_bounds"]


def check_bounds(spec: Any) -> dict[str, float]:
    """The spec's bounds on eta and theta, checked: positive, with --quantize optimal, on the
    crane model's modes.

    Parameters
    ----------
    spec : TableSpec
        The table's inputs.

    Returns
    -------
    dict of str to float
        ``eta_max`` / ``theta_max`` given, as floats.

    Raises
    ------
    InputError
        A bound not positive, without ``quantize='optimal'``, or with ``freqs`` given
        (bare frequencies carry no participation nor output coefficients).
    """
    out = {}
    for name, unit in (("eta_max", "m"), ("theta_max", "rad")):
        value = getattr(spec, name)
        if value is None:
            continue
        out[name] = check_positive(name, value, unit)
        if not quantize_mode(spec.quantize).lp or spec.freqs is not None:
            raise InputError(name, value, "--quantize optimal on the crane model's modes "
                             "(--plant, not --freqs / --from): a bound on sloshing needs each "
                             "mode's participation and eta/theta coefficients")
    return out


def spill_of(spec: Any) -> SpillBound | None:
    """The LP's bounds (:class:`msic.grid.optimal.SpillBound`) of the spec, on its plant's modes.

    Parameters
    ----------
    spec : TableSpec
        The table's inputs.

    Returns
    -------
    SpillBound or None
        None without a bound.
    """
    if spec.eta_max is None and spec.theta_max is None:
        return None
    from msic.grid.optimal import SpillBound

    return SpillBound.of(spec.plant.model(), spec.eta_max, spec.theta_max)


def with_bounds(tab: DriveTable, spec: Any) -> DriveTable:
    """The table with the spec's bounds and crane model recorded (unchanged without bounds).

    Parameters
    ----------
    tab : DriveTable
        The table.
    spec : TableSpec
        Its inputs.

    Returns
    -------
    DriveTable
    """
    if spec.eta_max is None and spec.theta_max is None:
        return tab
    return replace_table(tab, eta_max=spec.eta_max or 0.0, theta_max=spec.theta_max or 0.0,
                         plant_h_over_w=spec.plant.h_over_w, plant_l_over_h=spec.plant.l_over_h)
