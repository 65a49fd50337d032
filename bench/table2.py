"""The paper's Table 2 recomputed on the modal plant, printed beside the paper's FEM values.

Run: ``.venv/bin/python bench/table2.py`` (same as ``msic simulate --table2``).
For h/W = 0.1, 0.2, 0.3, 0.4 at l/H = 3: TORB's eta_rms and the fastest MSIC's
(designed from the plant's first three modes, then 0.1 s and 0.2 s longer),
the time penalty and the reduction; eta(W/2) relative to the container over the
paper's 8 s record (801 samples at 0.01 s).  A last block applies the paper's
own h/W = 0.1 command (its FFT frequencies 4.707, 6.275, 10.98 rad/s) to this
plant: what a design from slightly wrong frequencies costs here.
"""

from __future__ import annotations

from msic.core.move import plan_move
from msic.core.nominal import NOMINAL_FREQS
from msic.plant.model.crane import CraneParams
from msic.plant.model.merit import figures_of_merit
from msic.plant.model.slosh_model import modal_model
from msic.studies.inputs import torb_command
from msic.studies.table2 import format_table2, table2_rows


def main() -> None:
    print(format_table2(table2_rows()))
    plant = modal_model(CraneParams(), 6)
    base = figures_of_merit(plant, torb_command().profile).eta_rms
    print("\nthe paper's own h/W = 0.1 commands (designed from 4.707, 6.275, 10.98 rad/s) on "
          "this plant:")
    for tau in (None, 1.50, 1.60):
        mv = plan_move(NOMINAL_FREQS, 1.0, 0.4, 1.5, tau_a=tau)
        m = figures_of_merit(plant, mv.profile)
        print(f"  tau_a = {mv.tau_a:.4f} s, T = {mv.T:.2f} s: eta_rms = {1e3 * m.eta_rms:.4f} mm "
              f"(reduction {100 * (1 - m.eta_rms / base):.1f} %), residual |eta| <= "
              f"{1e3 * m.residual_eta:.3f} mm, |theta| <= {m.residual_theta * 57.29578:.3f} deg")


if __name__ == "__main__":
    main()
