"""The validator's check of a table's bounds on sloshing and swing: played through the crane.

A table written with ``--eta-max`` / ``--theta-max`` records the bounds and the crane
model they hold on (``PLANT_H_OVER_W``, ``PLANT_L_OVER_H``; :mod:`msic_codegen.spec.table_bounds`).
The check rebuilds that model (:func:`msic.plant.slosh_model.modal_model`, swing +
``PLANT_SLOSH_MODES`` sloshing modes), takes its lowest ``N_MODES`` modes (the table's
own frequencies, or the check fails), plays the table's playback -- the same
accelerations the drive holds per tick -- through :func:`msic.plant.simulate.simulate`
at every tick of the move, and holds the largest |eta| and |theta| to the bounds
(1e-9 relative).  The same peaks on every mode of the model are reported beside
them: the higher modes the table was not designed from.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from msic.core.profile import Profile
from msic_codegen.spec.table import DriveTable

__all__ = ["spill_checks"]


def spill_checks(rep: Any, tab: DriveTable, prof: Profile) -> None:
    """Add ``eta_max`` / ``theta_max`` checks (and a failed ``spill_model`` if the model differs).

    Parameters
    ----------
    rep : ValidationReport
        The report to add to.
    tab : DriveTable
        A table with ``eta_max`` or ``theta_max`` set.
    prof : Profile
        Its playback's accelerations.
    """
    from msic.plant.crane import CraneParams
    from msic.plant.simulate import simulate
    from msic.plant.slosh_model import modal_model
    from msic_codegen.spec.table_spec import PLANT_SLOSH_MODES

    h, ell = tab.plant_h_over_w, tab.plant_l_over_h
    full = modal_model(CraneParams.from_ratios(h, ell), n_slosh=PLANT_SLOSH_MODES)
    nm = len(tab.freqs)
    if nm > full.n_modes or not np.allclose(full.freqs[:nm], tab.freqs, rtol=1e-9):
        rep.add("spill_model", False, list(tab.freqs), [float(x) for x in full.freqs[:nm]],
                f"the crane model at h/W={h:g}, l/H={ell:g} does not have the table's modes")
        return
    t = np.arange(tab.ticks_total + 1) / tab.rate
    designed = simulate(full.first(nm), prof, t)
    every = simulate(full, prof, t)
    for name, bound, unit in (("eta", tab.eta_max, "m"), ("theta", tab.theta_max, "rad")):
        if bound <= 0:
            continue
        key = "eta_rel" if name == "eta" else "theta"
        peak = float(np.max(np.abs(designed.output(key))))
        peak_all = float(np.max(np.abs(every.output(key))))
        rep.add(f"{name}_max", peak <= bound * (1 + 1e-9), peak, bound,
                f"largest |{name}| ({unit}) at the {tab.ticks_total + 1} ticks of the move, "
                f"the table played through the crane model (h/W={h:g}, l/H={ell:g}) on its "
                f"{nm} designed modes; on all {full.n_modes} modes {peak_all:.6g}")
