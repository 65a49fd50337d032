"""The validator's check of a table's bounds on sloshing and swing: played through the crane.

A table written with ``--eta-max`` / ``--theta-max`` records the bounds and the crane
model they hold on (``PLANT_H_OVER_W``, ``PLANT_L_OVER_H``; :mod:`msic_codegen.spec.table_bounds`).
The check rebuilds that model (:func:`msic.plant.model.slosh_model.modal_model`, swing +
``PLANT_SLOSH_MODES`` sloshing modes), checks that its lowest ``N_MODES`` modes are the
table's own frequencies (or the check fails), plays the table's playback -- the same
accelerations the drive holds per tick -- through :func:`msic.plant.model.simulate.simulate`
at every tick of the move, and holds the largest |eta| and |theta| to the bounds
(1e-9 relative): on every mode of the model, the wall (``--bound-modes all``, the
default, and ``model``), or on the designed modes only where the header's options line
records ``--bound-modes designed`` (:func:`recorded_bound_modes`).  ``all`` holds the bound
with two more sloshing modes too (``WALL_GUARD_MODES``): that is judged as well
(``eta_max_guard``, to ``GUARD_TOL``).  Both figures are reported, and the wall with one
to four more sloshing modes than the model's (whether it has converged in the mode count).
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np

from msic.core.profile import Profile
from msic_codegen.spec.choices import (
    BOUND_MODES,
    DEFAULT_BOUND_MODES,
    GUARD_TOL,
    WALL_GUARD_MODES,
)
from msic_codegen.spec.table import DriveTable

__all__ = ["recorded_bound_modes", "spill_checks"]

_BOUND_MODES = re.compile(r"--bound-modes (\S+)")


def recorded_bound_modes(text: str) -> str:
    """The ``--bound-modes`` a header's options line records (the default where none).

    Parameters
    ----------
    text : str
        The header's text.

    Returns
    -------
    str
        A key of :data:`msic_codegen.spec.choices.BOUND_MODES` (an unknown value is
        returned as it stands, and fails the check).
    """
    from msic_codegen.header.render import OPTIONS_LABEL

    for line in text.splitlines():
        if OPTIONS_LABEL in line:
            found = _BOUND_MODES.search(line)
            if found:
                return found.group(1)
    return DEFAULT_BOUND_MODES


def spill_checks(rep: Any, tab: DriveTable, prof: Profile,
                 bound_modes: str = DEFAULT_BOUND_MODES) -> None:
    """Add ``eta_max`` / ``theta_max`` checks (and a failed ``spill_model`` if the model differs).

    Parameters
    ----------
    rep : ValidationReport
        The report to add to.
    tab : DriveTable
        A table with ``eta_max`` or ``theta_max`` set.
    prof : Profile
        Its playback's accelerations.
    bound_modes : str
        The modes the bounds hold on (:data:`msic_codegen.spec.choices.BOUND_MODES`):
        ``all`` judges the peak on every mode of the model and (``eta_max_guard``, to
        ``GUARD_TOL``) with ``WALL_GUARD_MODES`` more sloshing modes, ``model`` on every
        mode of the model, ``designed`` on the table's.
    """
    from msic.plant.model.crane import CraneParams
    from msic.plant.model.simulate import simulate
    from msic.plant.model.slosh_model import modal_model
    from msic_codegen.spec.table_spec import PLANT_SLOSH_MODES

    if bound_modes not in BOUND_MODES:
        rep.add("bound_modes", False, bound_modes, list(BOUND_MODES),
                "the modes the bounds hold on, as msic-codegen records them")
        return
    h, ell = tab.plant_h_over_w, tab.plant_l_over_h
    crane = CraneParams.from_ratios(h, ell)
    full = modal_model(crane, n_slosh=PLANT_SLOSH_MODES)
    nm = len(tab.freqs)
    if nm > full.n_modes or not np.allclose(full.freqs[:nm], tab.freqs, rtol=1e-9):
        rep.add("spill_model", False, list(tab.freqs), [float(x) for x in full.freqs[:nm]],
                f"the crane model at h/W={h:g}, l/H={ell:g} does not have the table's modes")
        return
    t = np.arange(tab.ticks_total + 1) / tab.rate
    designed = simulate(full.first(nm), prof, t)
    every = simulate(full, prof, t)
    extra = (1, 2, WALL_GUARD_MODES + 1, WALL_GUARD_MODES + 2)
    more = [simulate(modal_model(crane, n_slosh=PLANT_SLOSH_MODES + k), prof, t)
            for k in sorted(set(extra))]
    for name, bound, unit in (("eta", tab.eta_max, "m"), ("theta", tab.theta_max, "rad")):
        if bound <= 0:
            continue
        key = "eta_rel" if name == "eta" else "theta"
        peak = float(np.max(np.abs(designed.output(key))))
        peak_all = float(np.max(np.abs(every.output(key))))
        plus = [float(np.max(np.abs(r.output(key)))) for r in more]
        judged = peak if bound_modes == "designed" else peak_all
        where = (f"on all {full.n_modes} modes (the wall; the {nm} designed modes "
                 f"{peak:.6g})" if bound_modes != "designed" else
                 f"on its {nm} designed modes (--bound-modes designed; on all "
                 f"{full.n_modes} modes {peak_all:.6g})")
        rep.add(f"{name}_max", judged <= bound * (1 + 1e-9), judged, bound,
                f"largest |{name}| ({unit}) at the {tab.ticks_total + 1} ticks of the move, "
                f"the table played through the crane model (h/W={h:g}, l/H={ell:g}) {where}; "
                f"with 1, 2, 3 and 4 more sloshing modes "
                f"{', '.join(f'{x:.6g}' for x in plus)}")
        if bound_modes == "all":
            g = plus[WALL_GUARD_MODES - 1]
            rep.add(f"{name}_max_guard", g <= bound * (1 + GUARD_TOL), g, bound,
                    f"largest |{name}| ({unit}) with {WALL_GUARD_MODES} more sloshing modes "
                    f"than the model's (the guard --bound-modes all holds the bound on too, "
                    f"to {GUARD_TOL:g} relative)")
