"""What a drive table may deviate by: its residual bound and its jerk, with the limits.

Residuals are per mode, normalized as the project does: amplitude * w /
v_cruise (0: at rest; 1: an unshaped velocity step).  A float table is held to
:data:`msic.core.modal.RESIDUAL_LIMIT`; an int32 table (:mod:`msic_codegen.encoding.counts`:
steps ``A_k`` of Eq. 2 in 1/Q count/tick^2, C counts per metre) also to what
rounding its steps to whole units can leave.
"""

from __future__ import annotations

import numpy as np

from msic.core.modal import RESIDUAL_LIMIT
from msic_codegen.spec.table import DriveTable

__all__ = ["jerk_limit", "residual_limit", "table_jerk"]


def residual_limit(tab: DriveTable) -> float:
    """1e-9, or for int32 tables the proven bound of rounding each step to a unit.

    Each |delta A_k| < rate^2 / (Q C) (one unit), held L_k ticks in each of the two
    stages, so the normalized residual is below 2 rate ticks_accel / (Q C v_cruise).

    Parameters
    ----------
    tab : DriveTable
        The table.

    Returns
    -------
    float
        The largest normalized residual per mode the table may leave.
    """
    if tab.dtype != "int32":
        return RESIDUAL_LIMIT
    bound = 2.0 * tab.rate * tab.ticks_accel / (tab.q_scale * tab.counts_per_m * tab.v_cruise)
    return max(RESIDUAL_LIMIT, bound)


def table_jerk(tab: DriveTable) -> float:
    """Largest |a_(j+1) - a_j| * rate of the playback from rest to rest.

    Parameters
    ----------
    tab : DriveTable
        The table.

    Returns
    -------
    float
        m/s^3.
    """
    a = np.concatenate(([0.0], tab.playback().accel, [0.0]))
    return float(np.max(np.abs(np.diff(a)))) * tab.rate


def jerk_limit(tab: DriveTable) -> float:
    """The table's j_max (to rounding), or for int32 tables also 4 units of ACCEL_Q per tick.

    Each step rounds by half a unit and the count rounding moves a one-tick step by
    one more (:func:`msic_codegen.encoding.counts.encode_counts`): a jump grows by at most 3 units.

    Parameters
    ----------
    tab : DriveTable
        The table.

    Returns
    -------
    float
        m/s^3.
    """
    lim = tab.j_max * (1 + 1e-9)
    if tab.dtype == "int32":
        lim += 4.0 * tab.rate**3 / (tab.q_scale * tab.counts_per_m)
    return lim
