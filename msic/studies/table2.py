"""The paper's Table 2 (section 4.2.1): TORB against the fastest MSIC and longer ones.

The paper's values (FEM, l/H = 3, h/W = 0.1 .. 0.4) and its FFT-identified
frequencies, beside :func:`table2_rows`, the same table recomputed on the modal
plant of :mod:`msic.plant.model.slosh_model` (eta_rms over the 801-sample record, the
increase of T and the reduction of eta_rms relative to TORB), and
:func:`format_table2`, the two side by side as text.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from msic.plant.model.crane import CraneParams
from msic.plant.model.merit import merit_of
from msic.plant.model.simulate import record_times, simulate
from msic.plant.model.slosh_model import modal_model
from msic.studies.inputs import msic_command, torb_command

__all__ = [
    "PAPER_FFT_HALF_BIN", "PAPER_TABLE2", "PAPER_TORB_ETA_RMS", "Table2Row", "format_table2",
    "table2_rows",
]

"""The paper's FFT-identified frequencies at h/W = 0.1, l/H = 3 (section 4.2.1)."""
PAPER_FFT_HALF_BIN = 0.78
"""Half the FFT bin of the paper's 4 s record, 2 pi / 4 / 2 rad/s."""

PAPER_TABLE2: dict[float, tuple[tuple[float, float, float, float, float], ...]] = {
    # h/W: rows of (tau_a s, T s, increase %, eta_rms mm, reduction %), the paper's Table 2
    0.1: ((1.39, 5.14, 23.9, 0.4479, 89.6), (1.50, 5.25, 26.5, 0.2910, 93.2),
          (1.60, 5.35, 29.0, 0.2537, 94.1)),
    0.2: ((1.17, 4.92, 18.6, 0.4609, 86.5), (1.30, 5.05, 21.7, 0.3392, 90.1),
          (1.40, 5.15, 24.1, 0.2898, 91.5)),
    0.3: ((1.14, 4.89, 17.9, 0.4025, 85.3), (1.20, 4.95, 19.3, 0.3644, 86.7),
          (1.30, 5.05, 21.7, 0.3221, 88.2)),
    0.4: ((1.77, 5.12, 32.9, 0.2879, 94.2), (1.90, 5.65, 36.1, 0.2387, 95.2),
          (2.00, 5.75, 38.6, 0.2499, 95.0)),
}
PAPER_TORB_ETA_RMS = {0.1: 4.2886, 0.2: 3.4095, 0.3: 2.7341, 0.4: 4.9713}
"""TORB's eta_rms in mm at l/H = 3 (section 4.2.1)."""


@dataclass(frozen=True)
class Table2Row:
    """One row of the paper's Table 2 recomputed on the modal plant (SI, eta in m)."""

    h_over_w: float
    extra: float
    """tau_a minus the fastest's, s."""
    tau_a: float
    T: float
    increase: float
    """(T - T_TORB) / T_TORB."""
    eta_rms: float
    reduction: float
    """1 - eta_rms / eta_rms(TORB)."""
    eta_rms_torb: float
    T_torb: float
    freqs: tuple[float, ...]


def table2_rows(h_over_w: Sequence[float] = (0.1, 0.2, 0.3, 0.4), l_over_h: float = 3.0,
                extras: Sequence[float] = (0.0, 0.1, 0.2), design_modes: int = 3,
                n_slosh: int = 6, base: CraneParams | None = None) -> list[Table2Row]:
    """TORB vs the fastest MSIC (and longer ones) at each depth ratio, eta over the 8 s record.

    Parameters
    ----------
    h_over_w : sequence of float
        Depth ratios h/W.
    l_over_h : float
        Link ratio l/H.
    extras : sequence of float
        Extra seconds of tau_a over the fastest.
    design_modes, n_slosh : int
    base : CraneParams, optional

    Returns
    -------
    list of Table2Row
    """
    base = CraneParams() if base is None else base
    times = record_times()
    tb = torb_command()
    rows: list[Table2Row] = []
    for r in h_over_w:
        prm = base.with_(h=r * base.W, l=l_over_h * base.H)
        mdl = modal_model(prm, n_slosh)
        eta_t = merit_of(mdl, tb.profile, simulate(mdl, tb.profile, times)).eta_rms
        fast = msic_command(mdl, design_modes)
        for ex in extras:
            cmd = fast if ex == 0 else msic_command(mdl, design_modes, tau_a=fast.tau_a + ex)
            eta = merit_of(mdl, cmd.profile, simulate(mdl, cmd.profile, times)).eta_rms
            rows.append(Table2Row(r, ex, float(cmd.tau_a or 0.0), cmd.T, cmd.T / tb.T - 1, eta,
                                  1 - eta / eta_t, eta_t, tb.T,
                                  tuple(float(w) for w in mdl.freqs[:design_modes])))
    return rows


def format_table2(rows: Sequence[Table2Row]) -> str:
    """The rows as text, beside the paper's FEM values.

    Parameters
    ----------
    rows : sequence of Table2Row

    Returns
    -------
    str
    """
    out = ["Table 2 on the modal plant (l/H = 3, eta(W/2) relative to the container, 801 "
           "samples at 0.01 s), beside the paper's FEM values",
           "  h/W  | this plant:  tau_a      T   incr%  eta_rms mm  red.%  | paper:  tau_a     "
           "T   incr%  eta_rms  red.%"]
    by_h: dict[float, list[Table2Row]] = {}
    for r in rows:
        by_h.setdefault(r.h_over_w, []).append(r)
    for h, rs in by_h.items():
        paper = PAPER_TABLE2.get(round(h, 6), ())
        out.append(f"  {h:.1f}  TORB: T = {rs[0].T_torb:.2f} s, eta_rms = "
                   f"{1e3 * rs[0].eta_rms_torb:.4f} mm (paper "
                   f"{PAPER_TORB_ETA_RMS.get(round(h, 6), float('nan')):.4f} mm); designed from "
                   + ", ".join(f"{w:.4g}" for w in rs[0].freqs) + " rad/s")
        for i, r in enumerate(rs):
            p = paper[i] if i < len(paper) else None
            ptxt = (f"{p[0]:5.2f}  {p[1]:5.2f}  {p[2]:5.1f}  {p[3]:7.4f}  {p[4]:5.1f}"
                    if p else "")
            out.append(f"       {'+' + format(r.extra, '.2f') + ' s' if r.extra else 'fastest':>8}"
                       f"  {r.tau_a:7.4f}  {r.T:5.2f}  {100 * r.increase:5.1f}  "
                       f"{1e3 * r.eta_rms:9.4f}  {100 * r.reduction:5.1f}  |  {ptxt}")
    return "\n".join(out)
