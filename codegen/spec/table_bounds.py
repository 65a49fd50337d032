"""The bounds a drive table's design keeps, as the header records them (and its CRC covers).

- ``J_MAX``: the jerk limit, m/s^3 (``--j-max``);
- ``ETA_MAX``, ``THETA_MAX``: the wall elevation eta (relative to the container, m)
  and the swing theta (rad) at every tick of the move, on the designed modes of the
  crane model at ``PLANT_H_OVER_W``, ``PLANT_L_OVER_H`` (``--eta-max``,
  ``--theta-max``; :mod:`msic.grid.optimal_spill`), which the validator rebuilds to
  play the table through.

A table without a bound records none of them, so its header and CRC do not change.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from msic.errors import InputError, check_positive

if TYPE_CHECKING:
    from msic.grid.optimal import SpillBound
    from msic_codegen.spec.table import DriveTable

__all__ = ["bound_items", "check_bounds", "spill_of", "with_bounds"]


def bound_items(tab: DriveTable) -> list[tuple[str, float, str]]:
    """The design's bounds as (macro suffix, value, comment), in header and CRC order.

    Parameters
    ----------
    tab : DriveTable
        The table.

    Returns
    -------
    list of (str, float, str)
        Empty for a table without bounds.
    """
    out = [("J_MAX", tab.j_max, "jerk limit the table keeps, m/s^3 (every tick, rest to "
            "rest)")] if tab.j_max > 0 else []
    if tab.eta_max > 0 or tab.theta_max > 0:
        out += [("ETA_MAX", tab.eta_max, "|eta| (wall, m) at every tick of the move <= this; "
                 "0: none"),
                ("THETA_MAX", tab.theta_max, "|theta| (rad) at every tick of the move <= "
                 "this; 0: none"),
                ("PLANT_H_OVER_W", tab.plant_h_over_w, "the crane model they hold on: h/W"),
                ("PLANT_L_OVER_H", tab.plant_l_over_h, "and l/H")]
    return out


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
        if spec.quantize != "optimal" or spec.freqs is not None:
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
    from msic_codegen.spec.table import replace_table

    return replace_table(tab, eta_max=spec.eta_max or 0.0, theta_max=spec.theta_max or 0.0,
                         plant_h_over_w=spec.plant.h_over_w, plant_l_over_h=spec.plant.l_over_h)
