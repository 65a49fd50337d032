"""``msic compare --spill-curve``: the minimum move time against the bound on sloshing.

Prints the points of :func:`msic.studies.spill.spill_curve` (the tightest |eta|
bound per stage length and the move time) with TORB, MSIC-ZV and MSIC-ZVD beside
them, and draws them as a PNG: the staircase T(bound) from the unbounded optimum
down to the tightest bound looked at, the three commands as points.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from msic.studies.spill import SpillCurve

__all__ = ["format_curve", "plot_spill_curve"]


def format_curve(curve: SpillCurve) -> str:
    """The curve's points and the commands beside it, as text.

    Parameters
    ----------
    curve : SpillCurve

    Returns
    -------
    str
    """
    where = (f"on all {curve.n_modes} modes of the crane model, the wall"
             + (f", and on the {curve.guard_modes} of the crane with more sloshing modes"
                if curve.guard_modes else "") if curve.n_modes else "on the designed modes")
    lines = [f"minimum T against the bound on |eta| during the move (optimal-spill, stage "
             f"variant, {curve.rate:g} Hz; {curve.lp_solves} LPs, {curve.seconds:.1f} s)",
             f"  |eta| {where}",
             f"  {'stage ticks':>11} {'|eta| <= (mm)':>14} {'T (s)':>8}"]
    lines += [f"  {n:>11d} {1e3 * b:>14.4f} {t:>8.4f}"
              for n, b, t in zip(curve.ticks, curve.eta_bound, curve.T, strict=True)]
    lines += [f"  {name:>11} {1e3 * peak:>14.4f} {t:>8.4f}   (its peak during the move)"
              for name, peak, t in curve.others]
    return "\n".join(lines)


def plot_spill_curve(curve: SpillCurve, path: str, title: str = "") -> None:
    """T against the |eta| bound (a staircase) with TORB, MSIC-ZV and MSIC-ZVD as points.

    Parameters
    ----------
    curve : SpillCurve
    path : str
        The PNG to write.
    title : str
        The plot's title.

    Raises
    ------
    InputError
        ``path`` cannot be written.
    """
    import numpy as np

    from msic.io.atomic import check_output_path
    from msic.io.plots import pyplot, save_png

    check_output_path(path, "spill_curve")
    fig, ax = pyplot().subplots(figsize=(7, 4.2), constrained_layout=True)
    b = 1e3 * curve.eta_bound
    order = np.argsort(b)
    # each point is exact (the tightest bound at that T); between two points T is at most
    # the one at the tighter bound
    ax.step(b[order], curve.T[order], where="post", color="C0", lw=1.5,
            label="optimal-spill: fewest ticks with |eta| <= bound")
    ax.plot(b, curve.T, "o", color="C0", ms=3)
    ax.annotate("unbounded optimum", (b[0], curve.T[0]), textcoords="offset points",
                xytext=(6, -12), ha="left", fontsize=8)
    ax.annotate("tightest looked at", (b[-1], curve.T[-1]), textcoords="offset points",
                xytext=(6, -4), ha="left", fontsize=8)
    for (name, peak, t), mk in zip(curve.others, ("s", "^", "D"), strict=False):
        ax.plot(1e3 * peak, t, mk, ms=7, label=f"{name} ({1e3 * peak:.3g} mm, {t:.3f} s)")
    ax.set_xscale("log")
    ax.set_xlabel("bound on |eta(W/2)| at every tick of the move (mm)"
                  + (f", all {curve.n_modes} modes" if curve.n_modes else ""))
    ax.set_ylabel("move time T (s)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=9)
    save_png(fig, path)
